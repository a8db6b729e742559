"""Sky targets for a head that knows where it stands (`site:`): the Sun, the Moon, the planets and
bright stars (PyEphem's built-in theories), fixed RA/Dec, satellites (sgp4), their direction and
rate at any UTC, the head's aim (through the `rotator:` convention, over the top when the tilt
allows), the plan of a pass, and the live provider (`live.track(...)`). Needs `pantilt[sky]`.

    targets.py, bodies.py, satellite.py, elements.py   what is in the sky, and where
    observer.py, utc.py, refraction.py, direction.py    the site, time, refraction, direction + rate
    mount.py, aiming.py                                  az/el -> pan/tilt, branch choice, rise point
    pass_plan.py, check.py, trace_utc.py                 dry run, `sky check`, tracking traces

The live provider (`live.track(...)`) is live/sky_provider.py.
"""
