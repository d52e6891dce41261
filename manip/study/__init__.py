"""The study over many runs: the experiment registry and --set (`experiments`), sweeps over settings
(`sweep`), Section 5's learned Ψ (`learned_psi`), Section 6's claims (`claims`, `objects_experts`), the
noise curve (`noise`), Section 7's integrated scheme (`integrated`), the report (`report`), `manip
reproduce` (`reproduce`) and `manip ladder` (`ladder`, the user's file read by `estimator_file`); `manip
bench` is manip.bench. Whoever asks for a run here draws its figures from its folder. May import
manip.show and everything below it."""
