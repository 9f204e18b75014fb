"""What is read out of finished sessions: the one palette, the figure functions shared by the report
and the workbench, the paper's numbers, the report, and the 3-D rollout viewer."""
