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

.PHONY: all install demo demo-coersu test lint format ctest bench clean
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
	  "numpy>=1.22" "opencv-python-headless>=4.6" "pybullet>=3.2.5" "pillow>=9" "pypcd4>=1.1" "pytest>=7" "ruff>=0.4" \
	  "matplotlib>=3.5" "dask[distributed]>=2023.1"
	touch $@

# Editable install: Python sources are live; the C++ extension rebuilds when cpp/ or
# bindings/ change (this rule's prerequisites).
$(STAMP_PKG): $(STAMP_PY) $(CORE_SOURCES)
	$(PIP_INSTALL) --no-build-isolation -e ".[test]"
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
	$(VENV)/bin/ruff check python tests bench
	$(VENV)/bin/ruff format --check python tests bench
	clang-format --dry-run -Werror $(CPP_FILES)

format: install
	$(VENV)/bin/ruff format python tests bench
	$(VENV)/bin/ruff check --fix python tests bench
	clang-format -i $(CPP_FILES)

# The C++ tests (GoogleTest) and examples, without Python: a plain CMake build of the core.
ctest: $(STAMP_SYS)
	cmake -S . -B $(CTEST_DIR) -DCAMPROJ_BUILD_TESTS=ON -DCMAKE_BUILD_TYPE=Release
	cmake --build $(CTEST_DIR) -j2
	cd $(CTEST_DIR) && ctest --output-on-failure

test: lint
	$(MAKE) ctest
	$(PY) -m pytest -q

bench: install
	$(PY) bench/run.py

clean:
	rm -rf build out $(VENV)
