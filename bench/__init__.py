"""Benchmarks: each module prints a markdown table and writes JSON (bench/results/).

    python -m bench.inference --json bench/results/inference.json
    python bench/fleet.py --help          # the same module run as a file
    diffuseloco bench inference --help    # the same, through the one command

`bench` is an installed package (pyproject.toml), so its absolute imports (`bench._common`,
`server.process`) resolve the same way whether a module runs with `-m`, as a file, or from a
fresh clone after `make install`.
"""
