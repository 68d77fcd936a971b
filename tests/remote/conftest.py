"""A real S3-compatible server (moto's standalone server) on 127.0.0.1, a fresh bucket per test."""
from __future__ import annotations

import socket
import uuid
from pathlib import Path

import pytest

from tests.helpers import env_for

pytest.importorskip("s3fs")
moto_server = pytest.importorskip("moto.server")
import logging  # noqa: E402

logging.getLogger("werkzeug").setLevel(logging.WARNING)   # one line per request otherwise


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


CREDS = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1",
         "AWS_EC2_METADATA_DISABLED": "true"}


@pytest.fixture(scope="session")
def s3_endpoint():
    port = free_port()
    server = moto_server.ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    yield f"http://127.0.0.1:{port}"
    server.stop()


def make_bucket(endpoint: str, name: str | None = None) -> str:
    import boto3

    name = name or f"b{uuid.uuid4().hex[:12]}"
    boto3.client("s3", endpoint_url=endpoint, aws_access_key_id="testing", aws_secret_access_key="testing",
                 region_name="us-east-1").create_bucket(Bucket=name)
    return name


@pytest.fixture
def s3(s3_endpoint, tmp_path, monkeypatch):
    """(url of a fresh bucket/prefix, env for subprocesses with the endpoint and fake credentials)."""
    bucket = make_bucket(s3_endpoint)
    for k, v in CREDS.items():
        monkeypatch.setenv(k, v)
    monkeypatch.setenv("AWS_ENDPOINT_URL", s3_endpoint)
    monkeypatch.setenv("AWS_ENDPOINT_URL_OK", s3_endpoint)
    monkeypatch.setenv("AWS_CONFIG_FILE", str(tmp_path / "no-aws-config"))
    monkeypatch.setenv("AWS_SHARED_CREDENTIALS_FILE", str(tmp_path / "no-aws-credentials"))
    return f"s3://{bucket}/cache"


@pytest.fixture
def ws(tmp_path, s3):
    """A working directory, two private stores (a, b), a counter, env with the S3 endpoint."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    return {"cwd": cwd, "a": tmp_path / "a", "b": tmp_path / "b", "counter": tmp_path / "counter",
            "url": s3, "env": lambda store, counter=None, **kw: env_for(Path(store), counter, **kw)}
