"""teleteach."""
