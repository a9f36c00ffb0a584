"""Imported by the local batch's fork server: the row's modules (:mod:`cosim.batch.warm_row`),
then the compiled time loop and the controllers' kernels, loaded once before the rows fork, as
the simulator's modules are."""
from cosim.batch import warm_row  # noqa: F401  (imported for what it loads)
from cosim.batch.worker import warm_compiled_loop

warm_compiled_loop()
