"""One module per `smil` subcommand; each has `register(subparsers)` setting `run`."""
