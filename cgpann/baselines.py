"""The old import path of the weight-only ES, now cgpann/methods/weights_es.py (cgpann.compat, item 3, says why)."""

from cgpann.methods.weights_es import (
    FORMAT,
    FixedNetwork,
    WeightsESConfig,
    run_weights_es,
    run_weights_es_reference,
)

__all__ = ["FORMAT", "FixedNetwork", "WeightsESConfig", "run_weights_es", "run_weights_es_reference"]
