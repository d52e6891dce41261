"""The scheme-2 ladder as a benchmark: one row of statistics per run (`table`) and a user's
estimator in Python run on the ladder's test holds through a protocol (`external`). May import
manip.scheme2, manip.estimators, manip.runs, manip.physics, manip.errors; nothing above it
(`manip ladder`'s front end is manip.study.ladder)."""
