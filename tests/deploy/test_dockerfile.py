"""The Dockerfile, read as text (no Docker engine in CI): multi-stage on slim Python 3.11, only the
`serve` extra, no torch anywhere, a `gpu` target with onnxruntime-gpu, non-root at run time."""

from __future__ import annotations

import re
import shlex
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]


@dataclass
class Stage:
    name: str
    base: str
    instructions: list[tuple[str, str]] = field(default_factory=list)

    def all(self, keyword: str) -> list[str]:
        return [args for kw, args in self.instructions if kw == keyword]


def parse_dockerfile(text: str) -> tuple[dict[str, str], list[Stage]]:
    """Global ARG defaults and the stages, with continuation lines joined and comments dropped."""
    logical, current = [], ""
    for line in text.splitlines():
        if line.lstrip().startswith("#"):
            continue  # a comment, also inside a continued instruction
        if line.rstrip().endswith("\\"):
            current += line.rstrip()[:-1] + " "
            continue
        current += line
        if current.strip():
            logical.append(current.strip())
        current = ""
    global_args: dict[str, str] = {}
    stages: list[Stage] = []
    for line in logical:
        keyword, _, args = line.partition(" ")
        keyword = keyword.upper()
        if keyword == "FROM":
            parts = args.split()
            name = parts[2] if len(parts) >= 3 and parts[1].upper() == "AS" else str(len(stages))
            stages.append(Stage(name=name, base=parts[0]))
        elif not stages and keyword == "ARG":
            key, _, value = args.partition("=")
            global_args[key.strip()] = value.strip().strip('"')
        elif stages:
            stages[-1].instructions.append((keyword, args))
    return global_args, stages


@pytest.fixture(scope="module")
def dockerfile() -> tuple[dict[str, str], dict[str, Stage], list[Stage]]:
    global_args, stages = parse_dockerfile((REPO / "Dockerfile").read_text())
    return global_args, {s.name: s for s in stages}, stages


def expand(text: str, args: dict[str, str]) -> str:
    return re.sub(r"\$\{?(\w+)\}?", lambda m: args.get(m[1], m[0]), text)


def chain(stages: dict[str, Stage], name: str) -> list[Stage]:
    """A stage and the stages it is built FROM, nearest first."""
    out = [stages[name]]
    while out[-1].base in stages:
        out.append(stages[out[-1].base])
    return out


def pip_installs(stage: Stage) -> list[list[str]]:
    """The arguments of every `pip install` in the stage's RUN lines."""
    installs = []
    for run in stage.all("RUN"):
        lexer = shlex.shlex(run, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        commands: list[list[str]] = [[]]
        for token in lexer:
            if token and set(token) <= set("&|;()"):
                commands.append([])
            else:
                commands[-1].append(token)
        for words in commands:
            for i in range(len(words) - 1):
                if words[i].endswith("pip") and words[i + 1] == "install":
                    installs.append([w for w in words[i + 2 :] if not w.startswith("-")])
    return installs


def test_multi_stage_on_slim_python_311(dockerfile: Any) -> None:
    global_args, stages, ordered = dockerfile
    assert len(ordered) >= 3
    bases = [expand(s.base, global_args) for s in ordered if s.base not in stages]
    assert bases and all(re.fullmatch(r"python:3\.11-slim(-\w+)?", b) for b in bases), bases
    assert {"builder", "runtime", "gpu"} <= set(stages)
    assert ordered[-1].name == "runtime", (
        "`docker build .` without --target must give the CPU image"
    )


@pytest.mark.parametrize("target", ["runtime", "gpu"])
def test_targets_run_as_non_root(dockerfile: Any, target: str) -> None:
    _, stages, _ = dockerfile
    users = [u for stage in reversed(chain(stages, target)) for u in stage.all("USER")]
    assert users, f"{target} sets no USER"
    assert users[-1].split(":")[0] not in ("root", "0"), users[-1]
    entrypoint = [e for stage in reversed(chain(stages, target)) for e in stage.all("ENTRYPOINT")]
    assert entrypoint and "diffuseloco" in entrypoint[-1]


def test_installs_only_the_serve_extra_and_never_torch(dockerfile: Any) -> None:
    _, stages, ordered = dockerfile
    all_installs = [args for stage in ordered for args in pip_installs(stage)]
    project = [a for args in all_installs for a in args if a.startswith(".")]
    assert project == [".[serve]"], project
    for args in all_installs:
        for requirement in args:
            name = re.split(r"[\[<>=!~ ]", requirement, maxsplit=1)[0].lower()
            assert name not in ("torch", "torchvision", "pytorch"), requirement
            assert not re.search(r"\[(.*,)?\s*(train|dev)\s*(,.*)?\]", requirement), requirement
    # The runtime stage copies only the venv of the builder, not the source tree.
    copies = stages["runtime"].all("COPY")
    assert copies and all("--from=builder" in c and "/opt/venv" in c for c in copies), copies


def test_serve_extra_pulls_no_torch() -> None:
    """`.[serve]` (and the `sim` extra it includes) never depends on torch."""
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]

    def closure(extra: str, seen: set[str]) -> list[str]:
        requirements = []
        for req in extras[extra]:
            match = re.fullmatch(r"diffuseloco\[([\w,\s]+)\]", req.replace(" ", ""))
            if match:
                for sub in match[1].split(","):
                    if sub not in seen:
                        seen.add(sub)
                        requirements += closure(sub, seen)
            else:
                requirements.append(req)
        return requirements

    names = {
        re.split(r"[\[<>=!~; ]", r, maxsplit=1)[0].lower()
        for r in project["dependencies"] + closure("serve", {"serve"})
    }
    assert "torch" not in names
    assert {"onnxruntime", "eclipse-zenoh", "fastapi", "uvicorn", "mujoco"} <= names


def test_gpu_target_swaps_onnxruntime_for_onnxruntime_gpu(dockerfile: Any) -> None:
    global_args, stages, _ = dockerfile
    gpu_chain = chain(stages, "gpu")
    copies = [c for c in stages["gpu"].all("COPY")]
    builder = re.search(r"--from=(\S+)", copies[0])[1]
    assert builder in stages and builder != "builder"
    builder_runs = " ".join(stages[builder].all("RUN"))
    assert "pip uninstall -y onnxruntime" in builder_runs
    spec_default = [a for a in stages[builder].all("ARG") if a.startswith("ONNXRUNTIME_GPU_SPEC=")]
    assert spec_default and "onnxruntime-gpu" in spec_default[0]
    assert "CUDAExecutionProvider" in builder_runs
    # The CPU image never gets onnxruntime-gpu.
    for stage in chain(stages, "runtime") + [stages["builder"]]:
        assert "onnxruntime-gpu" not in " ".join(stage.all("RUN") + stage.all("ARG"))
    assert any("nvidia" in " ".join(s.all("ENV")).lower() for s in gpu_chain)


def test_osmesa_is_optional(dockerfile: Any) -> None:
    _, stages, _ = dockerfile
    runtime_chain = chain(stages, "runtime")
    args = [a for s in runtime_chain for a in s.all("ARG")]
    assert "WITH_VIDEO=0" in args, "video support is opt-in"
    runs = " ".join(r for s in runtime_chain for r in s.all("RUN"))
    assert re.search(r'if \[ "\$WITH_VIDEO" = "1" \]; then .*libosmesa6', runs)


def test_dockerignore_keeps_the_context_small() -> None:
    patterns = [
        p for p in (REPO / ".dockerignore").read_text().splitlines() if p and not p.startswith("#")
    ]
    included = {p[1:] for p in patterns if p.startswith("!")}
    text = (REPO / "Dockerfile").read_text()
    copied = set(re.findall(r"^COPY (?!--from)(\S+)", text, re.M))
    assert {c.rstrip("/") for c in copied} <= included | {"pyproject.toml", "README.md"}
    # Every package the wheel is built from, as pyproject.toml lists them: a package missing from
    # the image breaks `diffuseloco` at import (bench/ once did, in `docker compose up`).
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = [p.rstrip("*") for p in setuptools["packages"]["find"]["include"]]
    assert {"protocol", "server", "robot_client", "diffuseloco_cli", "bench"} <= set(packages)
    for package in packages:
        assert package in included and f"COPY {package}/" in text, package
