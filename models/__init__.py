"""Assembled systems and their parameter sets (installed as ``pbc_bond.models``)."""

#: modules that add sub-commands to the ``pbc-bond`` command line
CLI_MODULES = ("prototype_cli", "chapter2_cli", "fit_cli", "catalog_cli", "study_cli", "frequency_cli")

#: modules that register models in :data:`pbc_bond.registry.REGISTRY`
MODEL_MODULES = ("catalog",)
