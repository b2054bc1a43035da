"""`smil serve`: the web page a person drives the robot from."""

from __future__ import annotations

import sys

from app.auth import InsecureBindError, resolve_token
from app.commands.common import add_data_arg
from app.robots.flags import add_robot_flags, robot_config
from errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("serve", help="start the web server on the (simulated) robot")
    add_robot_flags(p)
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--rate", type=float, default=20.0, help="control loop rate, Hz")
    p.add_argument("--max-throttle", type=float, default=1.0,
                   help="teleop throttle limit, enforced by the server")
    p.add_argument("--viser-port", type=int, default=0,
                   help="loopback port of the 3D view's own server, which the page reaches "
                        "through this server's /viser/ (default: any free port)")
    p.add_argument("--no-viser", action="store_true", help="do not start the 3D view")
    p.add_argument("--jobs", choices=("local", "worker"), default="local",
                   help="where jobs from the page run unless they say: here (the default) or "
                        "on a `smil worker` that claims them (docs/deploy.md)")
    p.add_argument("--worker-lease", type=float, default=None, metavar="S",
                   help="a worker silent this long has its job marked interrupted (default 30)")
    p.add_argument("--name", default=None,
                   help="this server's name on its jobs in the catalog (default: host:data folder; "
                        "name it in a container, whose host name changes)")
    add_data_arg(p)
    p.set_defaults(run=run)


def run(args) -> int:
    import uvicorn

    from app.assembly import ServeConfig, build, page_url

    try:
        token, _ = resolve_token(args.host)
    except InsecureBindError as e:
        print(f"smil: error: {e}", file=sys.stderr)
        return 2
    if not 0 < args.max_throttle <= 1:
        raise UsageError(f"--max-throttle must be in (0, 1], got {args.max_throttle}")
    config = ServeConfig(robot=robot_config(args), host=args.host, port=args.port,
                         data=args.data, rate_hz=args.rate, viser=not args.no_viser,
                         viser_port=args.viser_port, max_throttle=args.max_throttle,
                         jobs_run_on=args.jobs, name=args.name)
    if args.worker_lease is not None:
        if not args.worker_lease > 0:
            raise UsageError(f"--worker-lease must be positive, got {args.worker_lease}")
        config.worker_lease_s = args.worker_lease
    app, state, token = build(config, token)
    url = page_url(config, token)
    where = state.robot.map_name or state.robot.details().get("port", "")
    print(f"SMIL Studio on the {state.robot.kind} robot ({where}); open\n\n"
          f"    {url}\n", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0
