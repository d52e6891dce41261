"""Section 7's integrated scheme: a visual prior that recognises an object's class before
contact and that the somatic evidence refines (`look`). May import manip.estimators,
manip.physics, manip.errors; nothing above it."""
