"""Zenoh's usrpwd on a served head (issue 22 item 12): Zenoh checks who connects against the
listener's `dictionary_file` alone, so a user and password without it would start and then refuse
every client; such a configuration is refused at start, in one line naming what is missing."""
from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("zenoh")

from pantilt.controller.errors import UsageError  # noqa: E402
from pantilt.controller.network.zenoh_setup import NetworkOptions, check_exposure  # noqa: E402

README_EXAMPLE = '{ transport: { auth: { usrpwd: { user: "rig", password: "s3cret-enough" } } } }'


def test_a_served_head_with_usrpwd_but_no_dictionary_file_is_refused(tmp_path):
    config_file = tmp_path / "zenoh.json5"
    config_file.write_text(README_EXAMPLE)
    options = NetworkOptions(listen=("tcp/0.0.0.0:17451",), config_file=str(config_file))
    with pytest.raises(UsageError, match="dictionary_file") as caught:
        check_exposure(options, serving=True)
    assert str(config_file) in str(caught.value)
    check_exposure(options, serving=False)       # a client only presents its user and password


def test_with_a_dictionary_file_it_is_served(tmp_path):
    users = tmp_path / "users.txt"
    users.write_text("rig:s3cret-enough\n")
    config_file = tmp_path / "zenoh.json5"
    config_file.write_text('{ transport: { auth: { usrpwd: { user: "rig", password: "s3cret-enough", '
                           f'dictionary_file: "{users}" }} }} }} }}')
    options = NetworkOptions(listen=("tcp/0.0.0.0:17452",), config_file=str(config_file))
    _, wide = check_exposure(options, serving=True)
    assert wide == ["tcp/0.0.0.0:17452"]


@pytest.mark.slow
def test_pantilt_serve_with_the_readme_example_says_what_is_missing_and_exits_2(tmp_path):
    config_file = tmp_path / "zenoh.json5"
    config_file.write_text(README_EXAMPLE)
    done = subprocess.run([sys.executable, "-m", "pantilt.controller", "serve", "--zenoh", "--sim",
                           "--listen", "tcp/127.0.0.1:17453", "--zenoh-config", str(config_file)],
                          capture_output=True, text=True, timeout=120)
    err = done.stderr.strip()
    assert done.returncode == 2 and len(err.splitlines()) == 1 and "dictionary_file" in err, err


def usrpwd_listener(tmp_path, port: int):
    """A bare Zenoh peer listening on loopback with usrpwd and a dictionary (no head behind it)."""
    import json

    import zenoh

    users = tmp_path / "users.txt"
    users.write_text("rig:s3cret-enough\n")
    config = zenoh.Config()
    for key, value in {"mode": "peer", "scouting/multicast/enabled": False,
                       "listen/endpoints": [f"tcp/127.0.0.1:{port}"],
                       "transport/auth/usrpwd": {"user": "rig", "password": "s3cret-enough",
                                                 "dictionary_file": str(users)}}.items():
        config.insert_json5(key, json.dumps(value))
    return zenoh.open(config)


def client_config(tmp_path, password: str):
    path = tmp_path / f"client-{password}.json5"
    path.write_text(f'{{ transport: {{ auth: {{ usrpwd: {{ user: "rig", password: "{password}" }} }} }} }}')
    return str(path)


@pytest.mark.parametrize("password, says_link", [("wrong-password", True), ("s3cret-enough", False)])
def test_a_refused_handshake_is_named_on_the_client_side(tmp_path, password, says_link):
    from pantilt.controller.errors import PortError
    from pantilt.controller.network.remote import RemoteHead

    listener = usrpwd_listener(tmp_path, 17461)
    try:
        options = NetworkOptions(connect=("tcp/127.0.0.1:17461",), config_file=client_config(tmp_path, password))
        with RemoteHead("cam", options) as head:
            with pytest.raises(PortError) as caught:
                head.request("describe", {})
        text = str(caught.value)
        assert "no head named cam answers" in text
        assert ("no Zenoh link to tcp/127.0.0.1:17461" in text and "dictionary_file" in text) == says_link, text
    finally:
        listener.close()
