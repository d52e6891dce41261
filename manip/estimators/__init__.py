"""The ladder's rungs of estimating a payload, compiled: their evidence (per sample and its
history blocks, `evidence`; the weak form of the measured q and the switch detector, `weakform`).
Scheme 2's compiled step (manip.scheme2.step) dispatches to them. May import manip.physics,
manip.paper, manip.errors; nothing above it."""
