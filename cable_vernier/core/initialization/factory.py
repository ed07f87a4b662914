"""The filters by name (``make_filter``): one parameter set for every method.

'window' takes nothing, 'elimination' ``coincidence_tolerance``, 'robust' the fields of
``RobustParams`` (or ``params=RobustParams(...)``). The paper's filters accept and ignore
the robust names, so that a caller switches methods with one set of parameters.
"""
from __future__ import annotations

from dataclasses import replace

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.base import InitFilter
from cable_vernier.core.initialization.elimination import EliminationFilter
from cable_vernier.core.initialization.robust import RobustFilter
from cable_vernier.core.initialization.robust_model import RobustParams
from cable_vernier.core.initialization.window import WindowFilter

METHODS = ('window', 'elimination', 'robust')


def make_filter(method: str, config: WinchConfig, **params: object) -> InitFilter:
    """A filter by name: 'window', 'elimination' (``coincidence_tolerance``) or 'robust'
    (keyword arguments of RobustParams, or ``params=RobustParams(...)``).

    The paper's filters have no error model: RobustParams names given to them (misread,
    prior_length, ...) are accepted and ignored, so a caller can switch methods with one
    set of parameters; any other name is an error.
    """
    robust_names = set(RobustParams.__dataclass_fields__) | {'params'}
    if method in ('window', 'elimination'):
        own = {'coincidence_tolerance'} if method == 'elimination' else set()
        unknown = sorted(set(params) - own - robust_names)
        if unknown:
            raise ValueError(f'{method} does not take {unknown}')
        kept = {k: v for k, v in params.items() if k in own}
        if method == 'window':
            return WindowFilter(config)
        return EliminationFilter(config, **kept)  # type: ignore[arg-type]
    if method == 'robust':
        given = params.pop('params', None)
        if given is not None:
            if not isinstance(given, RobustParams):
                raise ValueError('params must be a RobustParams')
            robust = replace(given, **params) if params else given  # type: ignore[arg-type]
        else:
            unknown = sorted(set(params) - robust_names)
            if unknown:
                raise ValueError(f'robust does not take {unknown}')
            robust = RobustParams(**params)  # type: ignore[arg-type]
        return RobustFilter(config, robust)
    raise ValueError(f'unknown method {method!r} (expected one of {", ".join(METHODS)})')
