"""The staged experiment pipeline: config validation, stages, artifact store, design and evaluation."""
