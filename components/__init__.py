"""The pbc-bond element library, by domain (installed as ``pbc_bond.components``)."""
