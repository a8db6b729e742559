"""pantilt on Eclipse Zenoh: one head served per process, pointed from anywhere on the network.

A served head answers under `<prefix>/<name>/` (prefix `pantilt` unless given):

    <prefix>/<name>/state    published at the state rate (50 Hz): the live state as JSON
    <prefix>/<name>/target   subscribed: the live commands of `pantilt follow` (controller/live/commands.py),
                             plus "frame": "head" (default) or "world" (the head's mount applies)
    <prefix>/<name>/cmd      a queryable: {"op": "move_to" | "home" | "run" | "stop" | "torque" |
                             "status" | "describe", ...}; replies carry the result or the error
                             (message, kind and exit code of the PantiltError tree)
    <prefix>/<name>/events   arrivals, faults, stops, refusals, dead-man stops

Discovery is explicit: multicast scouting is off unless asked for, and a session only reaches the
endpoints it is given (`--connect`, `--listen`, a Zenoh configuration file). A head obeys only the
keys under its own name: a put or query on a wildcard (`pantilt/*/target`) is refused and counted
(only the read-only `describe` answers a wildcard query, which `pantilt heads` uses).

Modules: `zenoh_setup` (Zenoh configuration from flags or a file), `wire` (the JSON of requests,
replies and errors), `server` (`HeadServer`, an adapter over the head's `HeadService`), `requests`
(the `cmd` ops and their replies), `remote` (`RemoteHead`, group commands).
The `eclipse-zenoh` package is optional (`pip install 'pantilt[zenoh]'`).
"""
