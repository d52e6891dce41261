"""Learned Psi (Section 5's expert preprocessing, learned): the experts as torch modules and the
layers' initialisation every scheme-2 network shares (`experts`), their compiled forward pass and
learning, and the structured experts on a learned tip kinematics (`kinematic`), whose tip network
learns by variable projection (`tip_learning`), and the output-error fit of a measured segment on
them (`segment_fit`). May import manip.physics, manip.errors; nothing
above it."""
