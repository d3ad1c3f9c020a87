# mp2sim — one plain Makefile.
# libmp2.a is built once from sim/, render/ and render/gen/ (every .c but main.c) and linked
# by every binary and every test; libmp2fmt.a holds the file formats alone (ISA tables,
# trace and .pmem, profile, machine config, utilities, the JSON reader, the per-PE table) and
# is all bin/tinspect links, so its link fails if the formats come to need the machine.  Objects live in $(BUILD), binaries
# in $(BIN).

CC      ?= cc
BUILD   ?= build
BIN     ?= bin
OPT     ?= -O2 -g
SAN     ?=
# The Debian packages of tools/deps.txt, checked (and installed when root) before anything is
# built: make test needs the test ones too; clean and data need none.  DEPS= skips the check.
DEPS    ?= $(if $(filter test asan,$(MAKECMDGOALS)),test,$(if $(filter-out clean data,$(or $(MAKECMDGOALS),all)),run))
ifneq ($(DEPS),)
ifneq ($(shell bash tools/deps.sh $(DEPS) >&2; echo $$?),0)
$(error Debian packages missing (tools/deps.txt): see the line above)
endif
endif
# NIfTI through nifti_clib (Debian libnifti2-dev ships no .pc file: its Debian paths otherwise)
NIFTI_CFLAGS := $(shell pkg-config --cflags nifti2 2>/dev/null || echo -isystem /usr/include/nifti)
NIFTI_LIBS   := $(shell pkg-config --libs nifti2 2>/dev/null || echo -lnifti2 -lznz)
WARN    := -Wall -Wextra -Wshadow -Wconversion -Wmissing-prototypes -Wstrict-prototypes
CFLAGS  := -std=c11 $(OPT) $(SAN) $(WARN) -D_POSIX_C_SOURCE=200809L -Iinclude -MMD -MP \
           $(shell pkg-config --cflags libpng 2>/dev/null) $(NIFTI_CFLAGS)
LDLIBS  := $(shell pkg-config --libs libpng 2>/dev/null || echo -lpng) $(NIFTI_LIBS) \
           -lz -lzstd -llz4 -lisal -lm -pthread
TESTLIBS := -lcmocka

LIB_SRC  := $(filter-out %/main.c sim/mpi_%.c,$(wildcard sim/*.c render/*.c render/gen/*.c))
LIB_OBJ  := $(LIB_SRC:%.c=$(BUILD)/%.o)
LIB      := $(BUILD)/libmp2.a
FMT_SRC  := sim/isa.c sim/util.c sim/program.c sim/trace.c sim/pmem.c sim/profile.c sim/config.c \
            sim/json.c sim/pestats.c
FMT_OBJ  := $(FMT_SRC:%.c=$(BUILD)/%.o)
FMT_LIB  := $(BUILD)/libmp2fmt.a

PROGS    := $(BIN)/mp2sim $(BIN)/pwarp $(BIN)/tinspect
TEST_SRC := $(wildcard tests/test_*.c)
TESTS    := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)

# bin/mp2sim-mpi: the PE array over MPI ranks (Open MPI's mpicc); `make all` builds it when
# mpicc is installed.
MPICC    ?= mpicc
MPI_PROG := $(if $(shell command -v $(MPICC) 2>/dev/null),$(BIN)/mp2sim-mpi)
MPI_SRC  := sim/mpi_main.c sim/mpi_net.c
MPI_OBJ  := $(MPI_SRC:%.c=$(BUILD)/mpi/%.o)

.PHONY: all test asan tsan clean run traces bench whatif paper data fuzz fuzz-build isadoc mpi explain
all: $(PROGS) $(MPI_PROG) $(BIN)/xcore-bench
mpi: $(BIN)/mp2sim-mpi

$(BUILD)/mpi/%.o: %.c
	@mkdir -p $(dir $@)
	OMPI_CC=$(CC) $(MPICC) $(CFLAGS) -c -o $@ $<

$(BIN)/mp2sim-mpi: $(MPI_OBJ) $(LIB)
	@mkdir -p $(BIN)
	OMPI_CC=$(CC) $(MPICC) $(CFLAGS) -o $@ $^ $(LDLIBS)

# The PE kernels (sim/pe.c), the router, the X-net and the reductions: let the vectoriser
# version loops -O2's "very cheap" model leaves scalar (element-wise integer and IEEE f32
# lanes: the results are the same).
VEC_FLAG := $(shell $(CC) -Werror -fvect-cost-model=cheap -x c -c /dev/null -o /dev/null \
              2>/dev/null && echo -fvect-cost-model=cheap)
$(BUILD)/sim/pe.o $(BUILD)/sim/router.o $(BUILD)/sim/xnet.o $(BUILD)/sim/reduce.o: CFLAGS += $(VEC_FLAG)

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c -o $@ $<

$(LIB): $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(FMT_LIB): $(FMT_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BIN)/mp2sim: $(BUILD)/sim/main.o $(LIB)
	@mkdir -p $(BIN)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS)

$(BIN)/pwarp: $(BUILD)/render/main.o $(LIB)
	@mkdir -p $(BIN)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS)

TOOL_OBJ := $(patsubst %.c,$(BUILD)/%.o,$(filter-out tools/xcore.c,$(wildcard tools/*.c)))
$(BIN)/tinspect: $(TOOL_OBJ) $(FMT_LIB)
	@mkdir -p $(BIN)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(LIB)
	$(CC) $(CFLAGS) -o $@ $^ $(TESTLIBS) $(LDLIBS)

# the chart writer is tested on its own
$(BUILD)/tests/test_svg: $(BUILD)/tools/svg.o

# what a screenshot holds (tests/e2e_report.sh)
$(BUILD)/tests/pngstat: $(BUILD)/tests/pngstat.o
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS)

# Every test binary runs from the repository root (tests read traces/ and tests/data/);
# cmocka prints its summary for each.  The end-to-end script runs the binaries.
# With clang installed, every fuzz target also runs for FUZZ_TEST_SECONDS on its corpus
# (0 skips them; make asan does).
FUZZ_TEST_SECONDS ?= 3
test: $(PROGS) $(MPI_PROG) $(BIN)/xcore-bench $(TESTS) $(BUILD)/tests/pngstat
	@BIN=$(BIN) BUILD=$(BUILD) PNGSTAT=$(BUILD)/tests/pngstat tools/run-tests.sh $(TESTS)
	@if [ "$(FUZZ_TEST_SECONDS)" = 0 ]; then :; \
	elif command -v clang >/dev/null 2>&1; then \
	    $(MAKE) --no-print-directory fuzz-build >/dev/null && \
	    bash tools/fuzz.sh $(FUZZ_TEST_SECONDS) $(FUZZ_TARGETS); \
	else echo "fuzz: clang is not installed: the fuzz targets were skipped"; fi

asan:
	$(MAKE) BUILD=build-asan BIN=build-asan/bin OPT="-O1 -g -fno-omit-frame-pointer" \
	        SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined" \
	        FUZZ_TEST_SECONDS=0 test

# The tests under ThreadSanitizer (the blocked engine's and the networks' host threads),
# with one copy of each lane kernel (MP2_NO_CLONES: see sim/pe.c).
tsan:
	$(MAKE) BUILD=build-tsan BIN=build-tsan/bin OPT="-O1 -g -DMP2_NO_CLONES" \
	        SAN="-fsanitize=thread" FUZZ_TEST_SECONDS=0 test

# The main job: the simulator on every trace in traces/ (or TRACE=...), one table; the frame
# traces are generated first if they are absent (built-in phantom, no data needed).
run: all
	@[ -n "$(TRACE)" ] || ls traces/frames/*.trace >/dev/null 2>&1 || BIN=$(BIN) bash tools/gen-frames.sh
	@BIN=$(BIN) TRACE=$(TRACE) bash tools/run.sh

# Regenerate the committed frame traces (traces/frames/) and microbenchmarks (traces/bench/).
traces: all
	BIN=$(BIN) bash tools/gen-frames.sh
	bash tools/gen-bench-traces.sh

# Simulator speed on the committed benchmark traces (public tools only: bash, date), and
# what sharing data between two host threads costs on this host (tools/xcore.c).
bench: all
	@BIN=$(BIN) bash tools/bench.sh

$(BIN)/xcore-bench: tools/xcore.c
	@mkdir -p $(BIN)
	$(CC) -std=c11 $(OPT) $(SAN) $(WARN) -D_POSIX_C_SOURCE=200809L -o $@ $< -pthread

# The README's what-if table: frames/s of the MR brain at 256³ and 512³ on the MP-2, 64K and
# 1M PEs at its speeds, and a current-technology machine (needs `make data`; long, and large
# runs need up to ~12 GiB of host memory: see tools/whatif.sh).
whatif: all
	@BIN=$(BIN) bash tools/whatif.sh

# The paper's tables next to the simulated ones (needs `make data`; long: every frame of
# Tables 1-7; SIZES="64 128" runs a subset).
paper: all
	@[ -f data/brain.256x256x109 ] || { echo "make paper needs the MR brain: run make data"; exit 2; }
	@BIN=$(BIN) bash tools/paper.sh

# Where the cycles of the balancing and precompositing variants go: WtO T=10 at 128³ and
# 256³ on 16K, four frames each, with `tinspect diff` between them (needs `make data`).
explain: all
	@[ -f data/brain.256x256x109 ] || { echo "make explain needs the MR brain: run make data"; exit 2; }
	@BIN=$(BIN) bash tools/explain.sh

# Real volumes from Debian packages, into data/ (nothing is installed system-wide).
data:
	bash tools/fetch-data.sh data

# Coverage-guided fuzzing with clang's libFuzzer: one target per parser (tests/fuzz/fuzz_*.c:
# trace, .pmem, machine config, raw/.den/NIfTI/.nii.gz volumes, --tf, --view, profile TSV),
# each seeded with its committed corpus tests/fuzz/corpus/<name>, FUZZ_SECONDS per target
# (default 60).  The library is built once more with clang and the sanitizers in build-fuzz/.
FUZZ_SECONDS ?= 60
FUZZ_TARGETS := $(patsubst tests/fuzz/%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZ_SAN     := -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
fuzz-build:
	$(MAKE) DEPS= CC=clang BUILD=build-fuzz BIN=build-fuzz/bin OPT="-O1 -g" WARN="$(WARN) -Wno-string-conversion" SAN="$(FUZZ_SAN)" \
	    build-fuzz/libmp2.a
	@for t in $(FUZZ_TARGETS); do \
	    clang -std=c11 -g -O1 -fsanitize=fuzzer,address,undefined -D_POSIX_C_SOURCE=200809L \
	        -Iinclude -o build-fuzz/$$t tests/fuzz/$$t.c build-fuzz/libmp2.a $(LDLIBS) || exit 1; \
	done
fuzz: fuzz-build
	@bash tools/fuzz.sh $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# Regenerate the README's ISA table from include/mp2/isa.def (a test checks it is current).
isadoc: $(BIN)/tinspect
	bash tools/isadoc.sh $(BIN)

clean:
	rm -rf build build-asan build-tsan build-fuzz bin

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
