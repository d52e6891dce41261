"""The ladder's rungs of estimating a payload, compiled, and what every rung is judged by: the
registry of rungs by name (`rungs`), Slotine and Li's adaptive laws (`adaptive`), the evidence of
the measured payload torque (per sample and its history blocks, `evidence`), the weak form of the
measured q and the switch detector (`weakform`), the output-error estimator (`output_error`, its
replaying members `output_error_members`), the Cramer-Rao bound of a hold (`bound`) and the
recognition measures (`recognition`). Scheme 2's compiled step (manip.kernels.step) dispatches to
them; design: docs/architecture.md. May import manip.physics, manip.paper, manip.errors; nothing
above it."""
