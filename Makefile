# sphkit developer targets. `make help` lists them.
.PHONY: help dev test test-rust test-python bench bench-compare lint docs

PY ?= python3
export PYO3_BUILD_EXTENSION_MODULE = 1

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

dev:  ## build the extension in release mode into python/sphkit (use with PYTHONPATH=python)
	cargo build --release --features python
	# copied beside it and renamed over it: a running process keeps the file it loaded (cp onto
	# a loaded extension rewrites its pages in place and crashes the process)
	cp target/release/libsphkit.so python/sphkit/_native.abi3.so.new
	mv -f python/sphkit/_native.abi3.so.new python/sphkit/_native.abi3.so

test-python: dev  ## run pytest against the in-tree build
	PYTHONPATH=python $(PY) -m pytest -q

test-rust:  ## cargo test (release profile, the one CI builds)
	cargo test --release

test: test-python test-rust  ## every test

bench:  ## cargo benches
	cargo bench

bench-compare:  ## the benchmark gate: headline cases of the working tree against REF=<commit> (GATE_ARGS: more flags)
	$(if $(REF),,$(error give the reference commit: make bench-compare REF=<last landed commit>))
	$(PY) bench/gate.py --ref $(REF) $(GATE_ARGS)

lint:  ## the quality gates CI runs: formatters, linters, the stub check, the type check of the package
	cargo fmt --check
	cargo clippy --release --all-targets --features python -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --features python
	ruff check python tests bench scripts
	ruff format --check python tests bench scripts
	$(PY) -m mypy.stubtest sphkit._native
	$(PY) -m mypy

docs:  ## the API reference from the docstrings (docs/api/_build/html), warnings as errors; needs the docs extra
	$(PY) -m sphinx -W --keep-going -b html docs/api docs/api/_build/html
