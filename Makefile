# Developer loop. CI runs .ci/run: the README's test command, with the checks
# of `lint` between the install and the tests.
.PHONY: build-dev test test-rust test-py lint fmt bench reproduce docs doctest docs-clean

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
	ruff check python tests benches examples docs
	ruff format --check python tests benches examples docs
	mypy --strict python/flexquant
	python -m mypy.stubtest flexquant._core

fmt:
	cargo fmt --all
	ruff format python tests benches examples docs

bench:
	cargo bench -p fm_core

# The documentation site (needs `pip install ".[docs]"` and a built flexquant:
# `make build-dev`, or `pip install .`): docs/_build/html/index.html, with
# the Rust core's `cargo doc` under rust/. Warnings are errors.
docs:
	RUSTDOCFLAGS="-D warnings" cargo doc -p fm_core --no-deps
	python -m sphinx -W --keep-going -b html docs docs/_build/html
	rm -rf docs/_build/html/rust && cp -r target/doc docs/_build/html/rust

# The examples in the docstrings.
doctest:
	python -m pytest --doctest-modules --pyargs flexquant -q

docs-clean:
	rm -rf docs/_build docs/generated docs/gallery docs/api.rst docs/sg_execution_times.rst

reproduce:
	flexquant reproduce --out out
