# trimopt: the two quick-start commands are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# the benchmarks' references (AeroSandbox needs numpy >= 2.2.6, pyNastran of the tests numpy < 2): own venv
BENCH_VENV  := .venv-bench
BENCH_PY    := $(BENCH_VENV)/bin/python
BENCH_STAMP := $(BENCH_VENV)/.installed
# the tests on numpy 2 (what pip gives a user today): without pyNastran, whose releases need numpy < 2
NP2_VENV    := .venv-numpy2
NP2_PY      := $(NP2_VENV)/bin/python
NP2_STAMP   := $(NP2_VENV)/.installed

.PHONY: demo test test-slow test-all test-numpy2 lint bench venv clean

venv: $(STAMP)

# $(call make_venv,DIR,EXTRA): a venv with trimopt (editable) and its extra; then the bytecode of the
# package, as pip writes it for installed ones (PYTHONDONTWRITEBYTECODE would otherwise make every command
# compile it again)
define make_venv
	test -x $(1)/bin/python || $(PYTHON) -m venv $(1)
	$(1)/bin/python -m pip install --quiet --upgrade pip
	$(1)/bin/python -m pip install --quiet -e '.[$(2)]'
	$(1)/bin/python -m compileall -q trimopt
	touch $(1)/.installed
endef

$(STAMP): pyproject.toml
	$(call make_venv,$(VENV),test)

demo: $(STAMP)
	$(VENV)/bin/trimopt trim models/cases/linear_cruise.toml --output out/linear_cruise.json
	$(VENV)/bin/trimopt trim models/cases/linear_cruise.toml --solver ipopt --quiet --output out/linear_cruise_ipopt.json
	MPLBACKEND=Agg $(PY) scripts/paper_fig1.py --output out/paper_fig1.png
	$(VENV)/bin/trimopt trim models/cases/transport_cruise_6dof.toml --derivatives --output out/transport_cruise_6dof.json
	MPLBACKEND=Agg $(PY) scripts/paper_fig2.py --output out/paper_fig2.png
	MPLBACKEND=Agg $(PY) scripts/paper_fig4.py --output out/paper_fig4.png
	MPLBACKEND=Agg $(PY) scripts/paper_fig3.py --summary out/rigid_vs_elastic.json --output out/paper_fig3.png
	$(VENV)/bin/trimopt derivatives models/cases/transport_cruise_elastic_rom.toml --output out/derivatives_rom.json
	MPLBACKEND=Agg $(PY) scripts/elastic_routes.py --output out/elastic_routes.md
	MPLBACKEND=Agg $(PY) scripts/rom_divergence.py --output out/rom_divergence.png
	$(VENV)/bin/trimopt trim models/nastran/ha144a.bdf --subcase 1 --output out/ha144a_subcase1.json
	$(VENV)/bin/trimopt derivatives models/nastran/ha144a.bdf --subcase 1 --quiet --output out/ha144a_derivatives.json
	MPLBACKEND=Agg $(VENV)/bin/trimopt trim models/cases/transport_cruise_elastic.toml --quiet --output out/transport_elastic.json --section-loads out/transport_elastic_loads.png --section-loads out/transport_elastic_loads.csv --vtk out/paraview
	$(VENV)/bin/trimopt trim models/cases/transport_cruise_elastic.toml --set newton.fsi=simultaneous --quiet --output out/transport_elastic_simultaneous.json
	$(VENV)/bin/trimopt sweep models/sweeps/turn_bank.toml --quiet --overwrite -o out/turn_bank
	@$(PY) scripts/demo_summary.py --out out

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

test-all: $(STAMP)
	$(PY) -m pytest -q

$(NP2_STAMP): pyproject.toml
	$(call make_venv,$(NP2_VENV),test-core)

test-numpy2: $(NP2_STAMP)
	@$(NP2_PY) -c "import numpy, sys; print('numpy', numpy.__version__); sys.exit(int(numpy.__version__.split('.')[0]) < 2)"
	$(NP2_PY) -m pytest -q -m "not slow" -p no:cacheprovider

lint: $(STAMP)
	$(VENV)/bin/ruff check trimopt tests scripts benchmarks
	$(VENV)/bin/mypy

$(BENCH_STAMP): pyproject.toml
	$(call make_venv,$(BENCH_VENV),bench)

bench: $(BENCH_STAMP)
	# like for like: one thread everywhere (BLAS and trimopt's VLM pool), nothing cached, unless a benchmark sets its own
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 TRIMOPT_NUM_THREADS=1 TRIMOPT_CACHE_DIR=off MPLBACKEND=Agg \
	  $(BENCH_PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(BENCH_VENV) $(NP2_VENV) out build *.egg-info
