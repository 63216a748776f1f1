"""A sweep on a local Dask cluster gives exactly the numbers of the in-process run."""

from __future__ import annotations

import pytest

from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import distributed

pytest.importorskip("dask.distributed")

pytestmark = pytest.mark.realtime  # starts a local cluster of worker processes


def test_local_cluster_sweep_is_identical_to_in_process():
    cfgs = [
        swarm_config.load_config(
            {
                "swarm": {"duration_s": 40, "distances_m": [2, 4], "targets": {"count": 10, "radius_m": 3}},
                "control": {"work_area_radius_m": dc},
            }
        )
        for dc in (2.0, 3.0)
    ]
    cfgs.append(
        swarm_config.load_config(
            {
                "swarm": {"duration_s": 40, "distances_m": [2, 4]},  # motion noise
                "robot": {"motion": {"heading_noise_rad_per_sqrt_s": 0.35}},
            }
        )
    )
    cfgs.append(swarm_config.load_config({"swarm": {"duration_s": 5, "engine": "plain", "distances_m": [2]}}))
    local = distributed.run_sweep(cfgs, 5, 6)
    ticks = []
    on_dask = distributed.run_sweep(cfgs, 5, 6, workers=2, chunk_reps=2, progress=ticks.append)
    assert distributed.results_equal(local, on_dask)
    assert len(ticks) == 4 * 3  # one progress tick per chunk


def test_the_local_cluster_refuses_a_peer_without_its_credentials():
    """Another account on the machine can reach loopback, but not the cluster's key (issue 24)."""
    import socket
    import ssl
    import urllib.error
    import urllib.request
    from urllib.parse import urlsplit

    from dask.distributed import Client

    with distributed.Runner(workers=1) as runner:
        address = runner._client.scheduler.address
        assert address.startswith("tls://127.0.0.1:"), address
        # The HTTP server dask starts anyway: loopback only, and it serves nothing.
        sockets = list(runner._cluster.scheduler.http_server._sockets.values())
        assert sockets and all(sock.getsockname()[0] == "127.0.0.1" for sock in sockets)
        http_port = sockets[0].getsockname()[1]
        for page in ("/health", "/info/main/workers.html", "/status", "/json/identity.json"):
            with pytest.raises(urllib.error.HTTPError) as answer:
                urllib.request.urlopen(f"http://127.0.0.1:{http_port}{page}", timeout=5)
            assert answer.value.code == 404
        host, port = urlsplit(address).hostname, urlsplit(address).port
        # Plain TCP speaking dask's protocol: no TLS, no conversation.
        with pytest.raises((OSError, TimeoutError, ValueError)):
            Client(f"tcp://{host}:{port}", timeout=3)
        # TLS without the cluster's client certificate: the handshake is refused.
        context = ssl.create_default_context()
        context.check_hostname, context.verify_mode = False, ssl.CERT_NONE
        with socket.create_connection((host, port), timeout=5) as raw:
            with pytest.raises((ssl.SSLError, OSError)):
                with context.wrap_socket(raw) as tls:
                    tls.sendall(b"x")
                    assert tls.recv(1) != b""  # a server that required a certificate hangs up
        # The cluster itself works: its own client holds the key.
        assert runner.run(
            distributed.make_chunks(
                [swarm_config.load_config({"swarm": {"duration_s": 5, "engine": "plain", "distances_m": [2]}})], 1, 2
            )
        )
