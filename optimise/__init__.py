"""Gradient-based parameter selection for diffveh (optax).

* :mod:`optimise.space`: the optimisable parameters, their documented bounds, ``apply`` and
  the sigmoid map to an unconstrained vector;
* :mod:`optimise.problem`: a lap as a differentiable function of those parameters
  (:class:`~optimise.problem.LapProblem`, gradient settings ``GRAD_CONFIG``);
* :mod:`optimise.adam`: Adam on the box, one jitted update step, history, best result;
* :mod:`optimise.run`: end to end (results file, checkpoint, plots, resume, Ctrl-C);
* :mod:`optimise.results`: the results-file format; :mod:`optimise.plots`: figures.

See docs/optimisation.md.
"""
