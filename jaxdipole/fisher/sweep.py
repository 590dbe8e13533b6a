"""Survey-design sweeps: many survey configurations at fixed cosmology, by vmap, and
across devices by jax.sharding.

A batch is a :class:`~jaxdipole.survey.SurveyNumbers` whose every leaf has a leading
axis of length n_configs (:func:`stack_numbers` builds one). The k-integrals do not
depend on the survey numbers (kernels.py), so one set serves the whole batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxdipole._stored import stored_jit
from jaxdipole.dipole.kernels import ForecastIntegrals
from jaxdipole.dipole.pipeline import forecast_from_integrals
from jaxdipole.errors import ConfigError
from jaxdipole.survey import SurveyNumbers


def stack_numbers(numbers: SurveyNumbers, n_configs: int, **varied) -> SurveyNumbers:
    """A batch of n_configs copies of ``numbers`` with the fields in ``varied`` replaced.

    Each varied value has shape [n_configs] (a scalar field, or the same value for every
    bin) or [n_configs, n_bins].
    """
    leaves = {}
    for name in SurveyNumbers.__dataclass_fields__:
        base = jnp.asarray(getattr(numbers, name))
        if name in varied:
            v = jnp.asarray(varied[name], dtype=float)
            if v.shape[0] != n_configs:
                raise ConfigError(
                    f"sweep field {name!r}: leading length {v.shape[0]}, expected {n_configs}"
                )
            if base.ndim == 1 and v.ndim == 1:
                v = jnp.broadcast_to(v[:, None], (n_configs,) + base.shape)
            leaves[name] = v
        else:
            leaves[name] = jnp.broadcast_to(base, (n_configs,) + base.shape)
    bad = set(varied) - set(leaves)
    if bad:
        raise ConfigError(f"sweep fields {sorted(bad)}: not SurveyNumbers fields")
    return SurveyNumbers(**leaves)


@stored_jit(static_argnames=("noise",))
def snr_sweep(batch: SurveyNumbers, integ: ForecastIntegrals, noise: str = "galaxy"):
    """Combined and per-bin S/N for every configuration: ([n], [n, n_bins])."""
    res = jax.vmap(lambda n: forecast_from_integrals(n, integ, noise=noise))(batch)
    return res.snr_all, res.snr_bins


def sharded_snr_sweep(
    batch: SurveyNumbers, integ: ForecastIntegrals, noise: str = "galaxy", devices=None
):
    """:func:`snr_sweep` with the configurations split across ``devices`` (default: all).

    The batch is padded to a multiple of the device count by repeating its last entry,
    placed with a NamedSharding over a 1-d mesh, and the padding dropped from the result.
    """
    devices = jax.devices() if devices is None else list(devices)
    n = jax.tree_util.tree_leaves(batch)[0].shape[0]
    pad = (-n) % len(devices)
    if pad:
        batch = jax.tree_util.tree_map(
            lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), batch
        )
    mesh = Mesh(np.array(devices), ("configs",))
    sharded = jax.device_put(batch, NamedSharding(mesh, PartitionSpec("configs")))
    replicated = jax.device_put(integ, NamedSharding(mesh, PartitionSpec()))
    snr_all, snr_bins = snr_sweep(sharded, replicated, noise=noise)
    return snr_all[:n], snr_bins[:n]
