# Quick start: `make demo` and `make test`. Each installs what is missing first:
# the Debian packages of packages-debian.txt, then a virtual environment in .venv
# with camproj built by pip (scikit-build-core + CMake + pybind11).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP_SYS  := $(VENV)/.system-deps
STAMP_PY   := $(VENV)/.python-deps
STAMP_PKG  := $(VENV)/.camproj-built
# The C++ core (headers, sources and private headers, one folder deep under cpp/src/) and
# the bindings; CPP_FILES adds the C++ tests and examples for clang-format.
CORE_SOURCES := $(wildcard cpp/include/camproj/*.hpp cpp/src/*.cpp cpp/src/*.hpp \
                  cpp/src/*/*.cpp cpp/src/*/*.hpp bindings/*.cpp bindings/*.hpp) \
                CMakeLists.txt pyproject.toml
CPP_FILES := $(filter %.cpp %.hpp,$(CORE_SOURCES)) \
             $(wildcard cpp/tests/*.cpp cpp/tests/*.hpp cpp/examples/*.cpp)
CTEST_DIR ?= build/ctest
DEMO_OUT ?= out/demo

.PHONY: all install demo demo-coersu test lint format ctest bench clean fuzz sanitize faults \
        wheel-check
all: install

$(STAMP_SYS): packages-debian.txt scripts/install-system-deps.sh
	bash scripts/install-system-deps.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	touch $@

# constraints.txt pins every version CI passed on, so a fresh clone installs exactly those.
PIP_INSTALL := $(PY) -m pip install -q -c constraints.txt

$(STAMP_PY): $(STAMP_SYS) pyproject.toml constraints.txt
	$(PIP_INSTALL) --upgrade pip
	$(PIP_INSTALL) "scikit-build-core>=0.8" "pybind11>=2.10" \
	  "numpy>=1.22" "opencv-python-headless>=4.6" "pybullet>=3.2.5" "pillow>=9" "pypcd4>=1.1" "pytest>=7" "pytest-xdist>=3.5" "ruff>=0.4" \
	  "matplotlib>=3.5" "dask[distributed]>=2023.1" "hypothesis>=6.100"
	touch $@

# Editable install: Python sources are live; the C++ extension rebuilds when cpp/ or
# bindings/ change (this rule's prerequisites). The extras (baselines: Open3D, for the
# detection studies' baseline arm; rerun, realsense, dask) are installed too, so that
# make test covers them.
$(STAMP_PKG): $(STAMP_PY) $(CORE_SOURCES)
	$(PIP_INSTALL) --no-build-isolation -e ".[test,baselines,rerun,realsense,dask]"
	touch $@

install: $(STAMP_PKG)

demo: install
	$(VENV)/bin/camproj demo --out $(DEMO_OUT)

# seed 002 (COERSU) on its default scene: train, classify, pick the egg
demo-coersu: install
	$(VENV)/bin/camproj coersu train --out $(DEMO_OUT)/coersu
	$(VENV)/bin/camproj coersu classify --out $(DEMO_OUT)/coersu/classify --prototypes $(DEMO_OUT)/coersu/prototypes.json
	$(VENV)/bin/camproj coersu pick --out $(DEMO_OUT)/coersu/pick --target egg --prototypes $(DEMO_OUT)/coersu/prototypes.json

lint: install
	$(VENV)/bin/ruff check python tests bench fuzz
	$(VENV)/bin/ruff format --check python tests bench fuzz
	clang-format --dry-run -Werror $(CPP_FILES)

format: install
	$(VENV)/bin/ruff format python tests bench fuzz
	$(VENV)/bin/ruff check --fix python tests bench fuzz
	clang-format -i $(CPP_FILES)

# The C++ tests (GoogleTest) and examples, without Python: a plain CMake build of the core.
ctest: $(STAMP_SYS)
	cmake -S . -B $(CTEST_DIR) -DCAMPROJ_BUILD_TESTS=ON -DCMAKE_BUILD_TYPE=Release
	cmake --build $(CTEST_DIR) -j2
	cd $(CTEST_DIR) && ctest --output-on-failure

# pytest-xdist spreads the tests over the machine's cores (PYTEST_WORKERS=0 runs them in
# one process); every worker has its own calibration cache and session fixtures.
PYTEST_WORKERS ?= auto
test: lint
	$(MAKE) ctest
	$(PY) -m pytest -q -n $(PYTEST_WORKERS)

bench: install
	$(PY) bench/run.py

# ---- reliability (docs/reliability.md); none of these is part of make test ----------
# make fuzz: Atheris over every _core binding (FUZZ_RUNS inputs, one call each), then the
# Hypothesis suite with its bigger profile.
FUZZ_RUNS ?= 100000
fuzz: install
	$(PIP_INSTALL) "atheris>=2.3"
	$(PY) fuzz/fuzz_bindings.py -runs=$(FUZZ_RUNS) -timeout=60 -rss_limit_mb=4096 \
	  -max_len=512 -print_final_stats=1
	CAMPROJ_HYPOTHESIS_PROFILE=bindings-fuzz $(PY) -m pytest -q tests/test_bindings_fuzz.py

# make sanitize: the extension (and cpp/tests, when there) built with AddressSanitizer and
# UndefinedBehaviorSanitizer in $(ASAN_BUILD), imported by a side environment $(ASAN_VENV)
# that sees .venv's packages but not its camproj; then the kernel tests under it.
ASAN_BUILD ?= build/asan
ASAN_VENV  ?= .venv-asan
ASAN_FLAGS := -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all \
              -fno-omit-frame-pointer -g -O1
# libstdc++ preloaded with libasan: python itself does not link it, and ASan's __cxa_throw
# interceptor must find it at start-up (else the first C++ exception aborts)
ASAN_ENV    = LD_PRELOAD="$$($(CXX) -print-file-name=libasan.so) $$($(CXX) -print-file-name=libstdc++.so)" \
              ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
              UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
KERNEL_TESTS := tests/test_cloud.py tests/test_saliency.py tests/test_light_kernel.py \
                tests/test_raster.py tests/test_track.py tests/test_separate.py \
                tests/test_plane.py tests/test_servo.py tests/test_bindings_fuzz.py \
                tests/test_vocab.py tests/test_ferns.py tests/test_coersu_kernels.py
SITE := $(shell $(PY) -c "import sysconfig; print(sysconfig.get_path('purelib'))" 2>/dev/null)
sanitize: install
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS="$(ASAN_FLAGS)" -DCAMPROJ_BUILD_PYTHON=ON \
	  -DPython_EXECUTABLE=$(abspath $(PY)) -Dpybind11_DIR=$$($(PY) -m pybind11 --cmakedir) \
	  $(if $(wildcard cpp/tests),-DCAMPROJ_BUILD_TESTS=ON)
	nice cmake --build $(ASAN_BUILD) -j2
	test -x $(ASAN_VENV)/bin/python || $(PY) -m venv --without-pip $(ASAN_VENV)
	echo "$(SITE)" > $$($(ASAN_VENV)/bin/python -c \
	  "import sysconfig; print(sysconfig.get_path('purelib'))")/camproj-deps.pth
	rm -rf $(ASAN_BUILD)/pkg && mkdir -p $(ASAN_BUILD)/pkg/camproj
	for f in python/camproj/*; do ln -s $(abspath .)/$$f $(ASAN_BUILD)/pkg/camproj/; done
	cp $(ASAN_BUILD)/_core*.so $(ASAN_BUILD)/pkg/camproj/
	$(if $(wildcard cpp/tests),$(ASAN_ENV) ctest --test-dir $(ASAN_BUILD) --output-on-failure)
	$(ASAN_ENV) PYTHONPATH=$(ASAN_BUILD)/pkg $(ASAN_VENV)/bin/python -c \
	  "import camproj._core as c, sys; sys.exit(0 if '$(ASAN_BUILD)' in c.__file__ else 1)"
	$(ASAN_ENV) PYTHONPATH=$(ASAN_BUILD)/pkg $(ASAN_VENV)/bin/python -m pytest -q \
	  -p no:cacheprovider $(KERNEL_TESTS)

# make faults: the results store under 20 kill -9 (make test runs 3 of them).
faults: install
	CAMPROJ_FAULT_KILLS=20 $(PY) -m pytest -q tests/test_store_faults.py

# make wheel-check: pip wheel . then that wheel into a fresh venv outside the tree, which
# runs camproj detect on a recorded frame and README's Python example (not in make test).
wheel-check: install
	bash scripts/wheel-check.sh

clean:
	rm -rf build out $(VENV) $(ASAN_VENV)
