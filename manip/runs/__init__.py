"""Run folders and the machinery both schemes train with: atomic writes, locks, checkpoints and
checked reading (`folders`); N seeds stepped in groups and the training run with exact resume
(`loop`); Section 6.2's time to criterion (`convergence`); the feedback-only run of `manip
simulate` (`simulate`). May import manip.physics (and manip.errors); nothing above it."""
