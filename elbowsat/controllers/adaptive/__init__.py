"""The paper's law, ``proposed`` (Tran, Ge and He 2016), one concept per file.

- ``law.py``: :class:`~elbowsat.controllers.adaptive.law.AdaptiveSaturatedController`, the
  controller: one sample of (4)–(28) and its state;
- ``literal.py``: ``literal``, the law as printed (a subclass that breaks the loop as the paper does);
- ``sliding.py``: the errors p, r, ω of (4), (5), (7), shared by every controller with a Λ;
- ``model_reference.py``: the model reference (16) and Lemma 1's bound;
- ``robust.py``: the robust term, Φ of (24), ε and the term of (26), ζ̄, and (28);
- ``loop.py``: the implicit part of a sample, the loop (24)–(26), (15)–(17) solved and the step of
  (16) and (27);
- ``constants.py``: the law's constants as one record, and the loop solve's tolerances;
- ``kernel.py``: the numba twins of those functions, and one compiled sample;
- ``compiled.py``: update() through that kernel (imported, with numba, only when a controller uses it).

The saturation (15) is the actuators' clip, :func:`elbowsat.models.actuators.saturate`, which the
plant applies too (one owner of ū). This file imports nothing. Import the controller from
:mod:`elbowsat.controllers` or from :mod:`elbowsat`.
"""

__all__: list[str] = []
