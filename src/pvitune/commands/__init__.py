"""Sub-commands of `pvitune`. Each module defines `register(subparsers)`, which adds its parser and sets
`run=<function(args) -> int>` as the parser default. Import heavy dependencies inside `run`, so that
`pvitune --help` stays fast."""
