"""Haptic categories: dynamic models of the grasp controllers, membership, context graphs."""

from __future__ import annotations

from controlbasis import hookimpl


@hookimpl
def cb_haptic_models():
    from .family import LINEAR_DYNAMICS

    return [LINEAR_DYNAMICS]


@hookimpl
def cb_describe_plugin(plugin):
    import sys

    if plugin is sys.modules[__name__]:
        return (__doc__ or "").splitlines()[0] + " (learner: haptic_models)"
    return None
