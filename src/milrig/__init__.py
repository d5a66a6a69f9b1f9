"""milrig: force-controlled model-in-the-loop test rigs with friction compensation.

Importing milrig changes nothing in the importing process (no environment variables, no thread
pools); the ``milrig`` command and its worker processes set themselves up in
:mod:`milrig._process`.

The Python API (:mod:`milrig.api`) is here by name - :func:`run`, :func:`identify`,
:func:`compare`, :func:`sweep`, :func:`reproduce` - and loaded on first use, so that importing
milrig stays light (no numba, no numpy)::

    import milrig
    r = milrig.run(compensator={"kind": "complete", "steps": 2}, sim={"duration": 10})
    r.summary(), r.to_pandas(), r.plot()
"""

_API = ("run", "identify", "compare", "sweep", "reproduce", "RunResult", "IdentifyResult",
        "CompareResult", "SweepResult", "ReproduceResult")

__all__ = list(_API)


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'milrig' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
