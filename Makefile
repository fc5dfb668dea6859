# Developer loop. CI runs .ci/run: the README's test command, with the checks
# of `lint` between the install and the tests.
.PHONY: build-dev test test-rust test-py lint fmt bench reproduce

build-dev:
	pip install -e ".[test]" --no-build-isolation

test: test-rust test-py

test-rust:
	cargo test -p fm_core

test-py:
	python -m pytest

lint:
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings
	ruff check python tests benches examples
	ruff format --check python tests benches examples
	mypy --strict python/flexquant
	python -m mypy.stubtest flexquant._core

fmt:
	cargo fmt --all
	ruff format python tests benches examples

bench:
	cargo bench -p fm_core

reproduce:
	flexquant reproduce --out out
