"""The training loop (:class:`~seairl.training.trainer.Trainer`), the recorder it calls
(evaluation, analysis export, Rerun), evaluation of a session, and transfer of a learned reward."""
