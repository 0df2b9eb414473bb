"""The faces of the product: the `esaco` CLI and (later) the Textual app."""
