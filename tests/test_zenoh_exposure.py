"""A served head listens on loopback unless told otherwise, and never beyond it unauthenticated."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("zenoh")

from pantilt.controller.errors import UsageError  # noqa: E402
from pantilt.controller.network.zenoh_setup import NetworkOptions, exposure, open_session, zenoh_config  # noqa: E402


def listen_of(config) -> list[str]:
    return json.loads(config.get_json("listen/endpoints"))


def test_by_default_a_served_head_listens_on_loopback_and_a_client_nowhere():
    assert listen_of(zenoh_config(NetworkOptions(), serving=True)) == ["tcp/127.0.0.1:7447"]
    assert listen_of(zenoh_config(NetworkOptions(), serving=False)) == []
    assert exposure(zenoh_config(NetworkOptions(), serving=True)) == ([], False)


@pytest.mark.parametrize("endpoint", ["tcp/0.0.0.0:17447", "tcp/[::]:17447", "udp/192.0.2.1:17447",
                                      "tcp/somehost.example:17447"])
def test_listening_beyond_loopback_without_authentication_is_refused(endpoint):
    with pytest.raises(UsageError, match="anyone who can reach it") as caught:
        open_session(NetworkOptions(listen=(endpoint,)), serving=True)
    assert endpoint in str(caught.value) and "--zenoh-config" in str(caught.value)


def test_a_configuration_with_a_user_and_password_or_tls_counts_as_authenticated(tmp_path):
    config_file = tmp_path / "zenoh.json5"
    config_file.write_text('{ transport: { auth: { usrpwd: { user: "head", password: "s3cret-enough" } } } }')
    options = NetworkOptions(listen=("tcp/0.0.0.0:17447",), config_file=str(config_file))
    assert exposure(zenoh_config(options, serving=True)) == (["tcp/0.0.0.0:17447"], True)
    tls_only = NetworkOptions(listen=("tls/0.0.0.0:17447",))
    assert exposure(zenoh_config(tls_only, serving=True)) == (["tls/0.0.0.0:17447"], True)
    local = NetworkOptions(listen=("tcp/127.0.0.1:17447", "tcp/[::1]:17448", "unixsock-stream/x.sock"))
    assert exposure(zenoh_config(local, serving=True)) == ([], False)


@pytest.mark.slow
def test_pantilt_serve_on_every_interface_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "-m", "pantilt.controller", "serve", "--zenoh", "--sim",
                           "--listen", "tcp/0.0.0.0:17449"], capture_output=True, text=True, timeout=120)
    err = done.stderr.strip()
    assert done.returncode == 2 and len(err.splitlines()) == 1 and "anyone who can reach it" in err, err
