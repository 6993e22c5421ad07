"""One module per `kiosk-mocap` subcommand: each has add_parser(subparsers) and run(args)."""
