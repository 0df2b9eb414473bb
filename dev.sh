#!/usr/bin/env bash
# Set the project up (idempotent, fast when already done) and run one job.
#
#   ./dev.sh run     set up, then open the terminal app on the paper scene with the simulated Uno
#   ./dev.sh plan    set up, then plan the paper scene with ESACO and print the result table
#   ./dev.sh test    set up, then run the whole test suite
#   ./dev.sh setup   set up only
#   ./dev.sh bench   set up, then run the planner benchmarks
#
# Set-up installs Debian packages (the AVR toolchain, simavr) when they are missing, creates a
# virtual environment in .venv and installs the project into it with its dev extras. It reruns pip
# only when pyproject.toml changes.
set -euo pipefail
cd "$(dirname "$0")"

# Everything a minimal Debian 12 lacks (CI proves it: .ci/run runs set-up and tests in a fresh
# debootstrap --variant=minbase root).
# libtbb12 and libgomp1: Intel TBB, the threading layer numba runs the colony's parallel loop on in
# every process (its idle workers sleep), and GNU OpenMP, the fallback where TBB is missing
# (core/jit.py); without either, numba's own workqueue layer runs the loop about twice as slowly
# (docs/benchmarks.md).
APT_PACKAGES=(python3 python3-venv make gcc libc6-dev pkg-config gcc-avr avr-libc avrdude
    simavr libsimavr-dev libelf-dev clang arduino-core-avr tmux libgomp1 libtbb12)
PY=${PYTHON:-python3}
VENV=.venv

say() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi
}

setup_apt() {
    local missing=()
    for p in "${APT_PACKAGES[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
    done
    if ! "$PY" -c 'import ensurepip, venv' >/dev/null 2>&1; then missing+=(python3-venv); fi
    if [ ${#missing[@]} -gt 0 ]; then
        say "installing Debian packages: ${missing[*]}"
        as_root apt-get update -qq
        DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq "${missing[@]}" >/dev/null
    fi
}

setup_venv() {
    local stamp="$VENV/.esaco-stamp" want
    want=$(cat pyproject.toml | sha256sum | cut -d' ' -f1)
    if [ -x "$VENV/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
        return 0
    fi
    say "installing Python packages into $VENV"
    [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
    if ! "$VENV/bin/python" -m pip install -e ".[dev]" >"$VENV/pip-install.log" 2>&1; then
        tail -n 30 "$VENV/pip-install.log" >&2
        echo "dev.sh: pip install failed; the whole log is in $VENV/pip-install.log" >&2
        exit 1
    fi
    "$VENV/bin/python" -c 'import core, numba, scipy' # fail loudly if the install did not work
    echo "$want" > "$stamp"
}

setup() {
    setup_apt
    setup_venv
    # numba compiles the planner's kernels once per machine (a minute or two); do it here, not in
    # a person's first plan. Loads numba only to see that nothing is missing when all is cached.
    "$VENV/bin/python" -m core.kernels --if-missing
    # The project's bytecode, so that no command compiles its sources (a shell with
    # PYTHONDONTWRITEBYTECODE=1 would otherwise do so in every process: about 0.07 s of a cold
    # `esaco plan`, docs/benchmarks.md). Python still checks each file's time stamp and reads the
    # source of one edited since.
    "$VENV/bin/python" -m compileall -q core esaco_tui hil >/dev/null
}

cmd=${1:-run}
shift || true
case "$cmd" in
    setup) setup ;;
    run)
        setup
        exec "$VENV/bin/esaco-tui" scenarios/paper-3-obstacles.toml --board sim --connect "$@"
        ;;
    plan)
        setup
        exec "$VENV/bin/esaco" plan scenarios/paper-3-obstacles.toml --algorithm esaco "$@"
        ;;
    test)
        setup
        "$VENV/bin/lint-imports" --no-cache  # the import contracts of pyproject.toml
        exec "$VENV/bin/python" -m pytest "$@"
        ;;
    bench)
        setup
        exec "$VENV/bin/python" scripts/bench_planners.py "$@"
        ;;
    *)
        echo "usage: ./dev.sh run|plan|test|setup|bench" >&2
        exit 2
        ;;
esac
