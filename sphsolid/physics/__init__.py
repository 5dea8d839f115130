"""Physics models, one per module, each citing its paper and equations."""
