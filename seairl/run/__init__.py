"""Running things: the command line (:mod:`seairl.run.cli`) and the reproduction grid."""
