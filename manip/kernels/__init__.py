"""Scheme 2's compiled sample: the named tuples it works on (`state`), the pipeline of one 2 ms
sample dispatching to the ladder's rungs and its keyword-argument front door (`step`), the paper's
estimation network compiled (`network_kernels`) and the output-error rung's epoch (`output_error_rung`).
May import manip.estimators, manip.integrated, manip.learned_psi, manip.physics, manip.paper,
manip.errors; nothing above it (manip.scheme2 runs it)."""
