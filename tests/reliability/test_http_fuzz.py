"""Bad input at HTTP: schemathesis against the live control surface's own OpenAPI schema (positive
and negative generation, with and without the token): no 5xx for any input. Then explicit cases:
out-of-range goals, malformed JSON, oversized uploads, path traversal in checkpoint names, wrong
content types. Nothing may be written outside the checkpoint directory."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable

from tests.support.servers import auth

EXAMPLES = 20  # per operation × mode × auth; ~600 requests in all
STREAMING = {"/events"}  # never ends: exercised in test_auth.py with a bounded read


@pytest.fixture
def live(server_factory: Any) -> Any:
    # A small upload limit so oversize cases stay cheap.
    return server_factory(max_upload_mb=1.0)


@pytest.fixture
def client(live: Any) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=live.http_url, timeout=30.0) as c:
        yield c


def _files_outside(root: Path, ckpt_dir: Path) -> set[Path]:
    return {p for p in root.rglob("*") if ckpt_dir not in p.parents and p != ckpt_dir}


def test_schemathesis_finds_no_5xx(live: Any, report: Any) -> None:
    schema = schemathesis.openapi.from_url(f"{live.http_url}/openapi.json")
    statuses: Counter[int] = Counter()
    server_errors: list[str] = []
    tried = 0
    skipped: list[Any] = []

    def fuzz_one(strategy: Any, headers: dict[str, str]) -> None:
        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        @given(case=strategy)
        def run(case: Any) -> None:
            nonlocal tried
            tried += 1
            response = case.call(base_url=live.http_url, headers=headers, timeout=30)
            statuses[response.status_code] += 1
            if response.status_code >= 500:
                server_errors.append(
                    f"{case.method} {case.formatted_path} -> {response.status_code}: "
                    f"{response.text[:200]}"
                )

        try:
            run()
        except Unsatisfiable:  # negative mode on an operation with nothing to break (GET /health)
            skipped.append(strategy)

    for result in schema.get_all_operations():
        operation = result.ok()
        if operation.path in STREAMING:
            continue
        for mode in (schemathesis.GenerationMode.POSITIVE, schemathesis.GenerationMode.NEGATIVE):
            for headers in ({}, auth(), auth("wrong-token-000")):
                fuzz_one(operation.as_strategy(generation_mode=mode), headers)
    report.add("http_schemathesis", requests=tried, statuses=dict(sorted(statuses.items())))
    report.add("http_5xx", schemathesis=len(server_errors))
    assert tried > 200
    assert not server_errors, "\n".join(server_errors[:10])


def test_out_of_range_and_malformed_goals(client: httpx.Client, report: Any) -> None:
    url = "/robots/go1/goal"
    bodies: list[Any] = [
        {"vx": 9.0, "yaw_rate": 0.0, "height": 0.27},
        {"vx": 0.3, "yaw_rate": -9.0, "height": 0.27},
        {"vx": 0.3, "yaw_rate": 0.0, "height": 2.0},
        {"vx": -1e308, "yaw_rate": 0.0, "height": 0.27},
        {"vx": 0.3, "yaw_rate": 0.0},
        {"vx": 0.3, "yaw_rate": 0.0, "height": 0.27, "extra": 1},
        {"vx": "fast", "yaw_rate": 0.0, "height": 0.27},
        {"vx": None, "yaw_rate": 0.0, "height": 0.27},
        {"vx": True, "yaw_rate": 0.0, "height": 0.27},
        [0.3, 0.0, 0.27],
        "0.3",
        None,
    ]
    statuses = [client.put(url, json=body, headers=auth()).status_code for body in bodies]
    raw = [
        '{"vx": NaN, "yaw_rate": 0.0, "height": 0.27}',
        '{"vx": Infinity, "yaw_rate": 0.0, "height": 0.27}',
        '{"vx": 1e999, "yaw_rate": 0.0, "height": 0.27}',
        '{"vx": 0.3, "yaw_rate": 0.0, "height": 0.27',
        "{" * 100_000 + "}" * 100_000,
        '{"vx": 0.3, "yaw_rate": 0.0, "height": 0.27, "pad": "' + "x" * 2_000_000 + '"}',
        "\xff\xfe garbage",
        "",
    ]
    headers = {**auth(), "Content-Type": "application/json"}
    statuses += [client.put(url, content=body, headers=headers).status_code for body in raw]
    report.count("http_explicit", "goals", len(statuses))
    assert all(400 <= s < 500 for s in statuses), list(zip(bodies + raw, statuses, strict=True))
    # Nothing above was published: no goal is known for the robot.
    assert client.get(url).status_code == 404


def test_wrong_content_types(client: httpx.Client, report: Any) -> None:
    good = json.dumps({"vx": 0.3, "yaw_rate": 0.0, "height": 0.27})
    cases = [
        ("PUT", "/robots/go1/goal", "text/plain", good),
        ("PUT", "/robots/go1/goal", "application/x-www-form-urlencoded", "vx=0.3&yaw_rate=0"),
        ("PUT", "/robots/go1/goal", "multipart/form-data; boundary=x", "--x--"),
        ("PUT", "/robots/go1/goal", "application/xml", "<goal/>"),
        ("POST", "/checkpoints", "application/json", '{"file": "a.onnx"}'),
        ("POST", "/checkpoints", "multipart/form-data", "no boundary"),
        ("POST", "/checkpoints", "multipart/form-data; boundary=zz", "--zz\r\nbroken"),
        ("POST", "/checkpoints", "text/plain", "hello"),
        ("POST", "/checkpoints/a.onnx/activate", "application/json", "{not json"),
    ]
    statuses = [
        client.request(m, u, content=b, headers={**auth(), "Content-Type": t}).status_code
        for m, u, t, b in cases
    ]
    report.count("http_explicit", "content_types", len(cases))
    # text/plain JSON is accepted by FastAPI's lenient body parsing; nothing may be a 5xx.
    assert all(s < 500 for s in statuses), list(zip(cases, statuses, strict=True))
    assert all(s != 201 for s in statuses[4:8]), "an upload without a file was stored"


def test_oversized_uploads_are_refused_and_leave_nothing(
    client: httpx.Client, live: Any, report: Any
) -> None:
    directory = live.context.registry.directory
    before = sorted(p.name for p in directory.iterdir())
    big = b"\x00" * (3 << 20)  # 3 MiB against a 1 MiB limit
    by_header = client.post(
        "/checkpoints", files={"file": ("big.onnx", big)}, headers=auth()
    ).status_code

    def chunked() -> Iterator[bytes]:  # no Content-Length: the limit must hold while streaming
        boundary = b"bnd"
        yield b'--bnd\r\nContent-Disposition: form-data; name="file"; filename="big2.onnx"\r\n'
        yield b"Content-Type: application/octet-stream\r\n\r\n"
        for _ in range(3):
            yield b"\x00" * (1 << 20)
        yield b"\r\n--" + boundary + b"--\r\n"

    streamed = client.post(
        "/checkpoints",
        content=chunked(),
        headers={**auth(), "Content-Type": "multipart/form-data; boundary=bnd"},
    ).status_code
    report.count("http_explicit", "oversized_uploads", 2)
    assert by_header == 413 and streamed == 413
    assert sorted(p.name for p in directory.iterdir()) == before, "a partial upload was left"


TRAVERSAL_NAMES = [
    "..%2F..%2Fescaped.onnx",
    "%2E%2E%2Fescaped.onnx",
    "..%5Cescaped.onnx",
    "%2Ftmp%2Fescaped.onnx",
    "..%252Fescaped.onnx",
    "%C0%AE%C0%AE%2Fescaped.onnx",
    "r%C3%A9sum%C3%A9.onnx",
    "%E2%80%AEescaped.onnx",
    "a.onnx%00.txt",
    "CON.onnx%2F..",
    ".hidden.onnx",
    "a" * 300 + ".onnx",
]


def test_path_traversal_in_checkpoint_names(
    client: httpx.Client, live: Any, tmp_path: Path, report: Any
) -> None:
    directory = live.context.registry.directory
    outside_before = _files_outside(tmp_path, directory)
    active = live.context.registry.active.checkpoint_id
    statuses: list[tuple[str, int]] = []
    for name in TRAVERSAL_NAMES:
        url = f"{live.http_url}/checkpoints/{name}/activate"
        statuses.append((name, client.post(httpx.URL(url), headers=auth()).status_code))
    upload_names = [
        "../escaped.onnx",
        "../../escaped.onnx",
        "/tmp/escaped.onnx",
        str(tmp_path / "escaped.onnx"),
        "..\\escaped.onnx",
        "résumé.onnx",
        "\u202eescaped.onnx",
        "a.onnx\x00.txt",
        "sub/dir.onnx",
        ".",
        "a" * 300 + ".onnx",
    ]
    for name in upload_names:
        # As the form field and as the multipart file name.
        r1 = client.post(
            "/checkpoints", files={"file": ("x.onnx", b"data")}, data={"name": name}, headers=auth()
        )
        r2 = client.post("/checkpoints", files={"file": (name, b"data")}, headers=auth())
        statuses += [(f"name={name!r}", r1.status_code), (f"filename={name!r}", r2.status_code)]
    # No name at all (an empty form field falls back to the file name, here empty too).
    r3 = client.post(
        "/checkpoints", files={"file": ("", b"data")}, data={"name": ""}, headers=auth()
    )
    statuses.append(("empty", r3.status_code))
    report.count("http_explicit", "path_traversal", len(statuses))
    bad = [(n, s) for n, s in statuses if not 400 <= s < 500]
    assert not bad, bad
    assert _files_outside(tmp_path, directory) == outside_before, "a file escaped the directory"
    assert not list(Path("/tmp").glob("escaped.onnx"))
    assert sorted(p.name for p in directory.glob("*.onnx")) == ["a.onnx", "b.onnx"]
    assert live.context.registry.active.checkpoint_id == active
