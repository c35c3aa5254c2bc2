"""The offline-dataset contract shared by the simulator, the labellers and the learners:
`contract.dataset` (the schema of the .npz files, loading and validation at the boundary,
episode runs) and `contract.labels` (diagnostics of a reward labelling against the true
reward). It needs numpy and scipy only, so `otr` and `iql`'s learner import neither
gymnasium nor SAPIEN."""
