"""The networks a saved file may build.

A checkpoint or predictor bundle is data: the class it names is looked up in ``ENCODERS``, checked before
anything is called, and built with plain keyword arguments. Nothing it holds reaches ``hydra.utils.instantiate``
or an import, so a crafted file cannot name ``builtins.open`` or ``os.system`` and have it run.
"""
from __future__ import annotations

from collections.abc import Mapping

from torch import nn

from cg.errors import UserError
from cg.model.encoders import GATEncoder, GCNEncoder, MLPEncoder, PropagationEncoder, RoomNodeEncoder, SAGEEncoder

ENCODERS: Mapping[str, type[nn.Module]] = {
    f"{cls.__module__}.{cls.__name__}": cls
    for cls in (GCNEncoder, GATEncoder, SAGEEncoder, MLPEncoder, PropagationEncoder, RoomNodeEncoder)
}
_PLAIN = (bool, int, float, str, type(None))


def _plain(value: object) -> bool:
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return isinstance(value, _PLAIN)


def build_encoder(net: object, source: str) -> nn.Module:
    """The network that ``net`` (a ``model.net`` config read from ``source``) describes, if it is one of ours."""
    if not isinstance(net, Mapping):
        raise UserError(f"{source}: model.net is a {type(net).__name__}, expected a mapping with a _target_")
    target = net.get("_target_")
    if target not in ENCODERS:
        raise UserError(f"{source}: refused to build model.net._target_={target!r}: a saved model may only name "
                        f"one of {', '.join(ENCODERS)}")
    kwargs = {key: value for key, value in net.items() if key != "_target_"}
    refused = sorted(str(key) for key, value in kwargs.items() if str(key).startswith("_") or not _plain(value))
    if refused:
        raise UserError(f"{source}: refused model.net keys {refused}: expected plain numbers, strings and lists")
    try:
        return ENCODERS[target](**kwargs)
    except (TypeError, ValueError) as error:
        raise UserError(f"{source}: model.net does not fit {target}: {error}") from None
