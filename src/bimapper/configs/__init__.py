"""The shipped configs (package data): ``--config NAME`` resolves ``NAME.yaml`` here
(docs/config.md lists them). No code lives in this package."""
