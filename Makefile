# vsphere: the two commands of the README, and the ones around them.
#   make demo   experiment 1 of the paper, figures in runs/exp1-paper/
#   make test   every test
# Both install the Debian packages the opencv crate needs when pkg-config
# cannot find OpenCV (as root, or through sudo).

SHELL := /bin/bash
CARGO ?= cargo
DEB_PACKAGES := libopencv-dev libopencv-contrib-dev clang libclang-dev pkg-config
DEMO_OUT := runs/exp1-paper

.PHONY: deps build demo demo-all test python-test bench figures figures-quick speed accuracy realism mutants fuzz-smoke fuzz test-slurm clean

deps:
	@if pkg-config --exists opencv4 2>/dev/null && command -v clang >/dev/null; then \
	  echo "deps: OpenCV $$(pkg-config --modversion opencv4) and clang found"; \
	else \
	  SUDO=; [ "$$(id -u)" -eq 0 ] || SUDO=sudo; \
	  echo "deps: installing $(DEB_PACKAGES)"; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $(DEB_PACKAGES); \
	fi

build: deps
	$(CARGO) build --release --locked

demo: build
	./target/release/vsphere simulate datasets/scenarios/exp1-paper.toml --out $(DEMO_OUT)
	@echo "figures: $(DEMO_OUT)/{image_trajectories,errors,translational_velocity,rotational_velocity}.{png,svg}"
	@echo "(the paper's setting, 2 px² noise and 10% model error: the run ends 'settled' at its noise floor, printed above, not 'converged')"

demo-all: build
	./target/release/vsphere simulate --all datasets/scenarios --out runs

# Tests build in release mode: the same artefacts serve `make demo`, and
# the closed-loop tests run hundreds of iterations.
test: deps
	time $(CARGO) test --release --locked
	time $(MAKE) python-test

# The Python package, as the README installs it: a venv, `pip install .`
# (maturin, from PyPI into pip's build environment, builds python/ against
# the same target folder), the example, then its pytest suite. The venv
# takes from PyPI: numpy (the package's one dependency), pytest and pandas
# (for Run.to_pandas) for the tests, and the independent tools the
# recording tests write and read ROS 2 bags with: the official MCAP
# writer and reader (mcap, mcap-ros2-support, with zstandard and lz4 for
# chunk compression), Pillow for PNG and JPEG, jsonschema for the status
# channel's schema. The package reads and writes videos through the helper
# vsphere-opencv, which VSPHERE_OPENCV names (or PATH holds).
PY_VENV := target/python-venv
# The build here covers the whole workspace, so that the library's
# dependencies get the features the Python package adds (numpy's
# num-complex and ndarray's matrixmultiply) and maturin's build finds the
# library, kornia and nalgebra already built. The test build above cannot
# serve: the dev-dependencies add features of their own.
python-test: deps
	$(CARGO) build --release --locked --workspace
	[ -x $(PY_VENV)/bin/python ] || python3 -m venv $(PY_VENV)
	$(PY_VENV)/bin/pip install --quiet --disable-pip-version-check pytest pandas \
	  mcap mcap-ros2-support zstandard lz4 pillow jsonschema
	$(PY_VENV)/bin/pip install --quiet --disable-pip-version-check .
	VSPHERE_OPENCV=$(CURDIR)/target/release/vsphere-opencv $(PY_VENV)/bin/python examples/servo_loop.py --plot target/servo_loop.png
	cd python/tests && VSPHERE_BIN=$(CURDIR)/target/release/vsphere VSPHERE_OPENCV=$(CURDIR)/target/release/vsphere-opencv \
	  $(CURDIR)/$(PY_VENV)/bin/python -m pytest -q -p no:cacheprovider

bench: deps
	$(CARGO) bench --locked

# Every figure the README quotes, regenerated with the command beside it
# (scripts/figures.py writes docs/figures.md and the README's block).
# `figures` includes `cargo bench` and the loop timings: run it on an idle
# machine (about 20 min); `figures-quick` keeps the last timings.
figures: build
	python3 scripts/figures.py

figures-quick: build
	python3 scripts/figures.py --no-speed

# docs/speed.md: every image scenario's closed loop (bench-loop, one
# thread, 500 iterations) with its own settings and with tracking off, its
# ratio to a bare AprilTag pass, its corner RMS, and the peak memory of
# bench-loop and of the scenario's own 500-iteration run (~35 min, idle
# machine).
speed: build
	python3 scripts/speed_table.py

# docs/realism.md and docs/realism/: every renderer effect alone and all
# together against the corners and the closed loop, and where motion blur,
# shot noise and the mirror's body break it (about 4 min on 2 cores).
realism: build
	./target/release/vsphere realism-study --out docs/realism --report docs/realism.md

# docs/accuracy.md and docs/accuracy/: the estimation options against the
# paper's law and the baselines under the paper's noise, 20 paired seeds in
# geometry and IMAGE_SEEDS with images in the loop (5: about 14 min on 2
# cores, most of it exp2's noisy catadioptric images at 5 Hz; 20: about an hour).
IMAGE_SEEDS ?= 5
accuracy: build
	./target/release/vsphere accuracy-study --seeds 20 --image-seeds $(IMAGE_SEEDS) --out docs/accuracy --report docs/accuracy.md

# Mutation testing of the math modules (cargo-mutants, installed if
# missing), a round-robin sample: MUTANTS_SHARD=all for every mutant.
# Not part of `make test`; docs/mutants.md reports what survives.
MUTANTS_SHARD ?= 0/12
mutants: deps
	scripts/mutants.sh $(MUTANTS_SHARD)

# cargo-fuzz targets (fuzz/): 30 s each here, FUZZ_SECONDS each with `make fuzz`.
# Not part of `make test`.
FUZZ_SECONDS ?= 600
fuzz-smoke: deps
	scripts/fuzz.sh 30

fuzz: deps
	scripts/fuzz.sh $(FUZZ_SECONDS)

# A one-node Slurm (Debian's slurm-wlm, as root) runs the smoke sweep as a
# job array; the merged shards must equal a single run. Not part of `make test`.
test-slurm: deps
	scripts/test-slurm.sh

clean:
	$(CARGO) clean
	rm -rf runs
