"""Errors raised when a configuration violates a condition of the paper."""


class ConfigurationError(ValueError):
    """A scenario, graph, Byzantine set or step size that the theory or a filter cannot work with.

    The message names the violated condition (with the paper's label where there is one) and the offending values.
    """


class RunFailedError(RuntimeError):
    """A run that started and failed: the regular states diverged (non-finite, or beyond the simulator's clip).

    The message names the step and the likely cause (a step size outside the theory's domain)."""
