# Sourced by scripts/install-*.sh (not run by itself): `apt_install WHAT PACKAGE...` installs
# Debian packages with apt-get, as root or through sudo, waiting for another install's dpkg lock
# rather than failing, and prints how long it took. Exits 1 with a message naming WHAT and the
# packages when there is no apt-get, or neither root nor sudo.

apt_install() {
    what=$1
    shift
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "$what: no apt-get here; install $* by hand" >&2
        exit 1
    fi
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then
            sudo="sudo"
        else
            echo "$what: needs root (or sudo) to run apt-get install $*" >&2
            exit 1
        fi
    fi
    start=$(date +%s)
    $sudo apt-get -o DPkg::Lock::Timeout=600 update -q
    DEBIAN_FRONTEND=noninteractive $sudo apt-get -o DPkg::Lock::Timeout=600 install -y -q --no-install-recommends "$@"
    echo "$what: installed in $(($(date +%s) - start)) s: $*"
}
