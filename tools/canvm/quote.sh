# quote.sh - POSIX shell quoting for what canvm.sh hands to the VM (sourced, not run).
# The VM runs the job with the host's /bin/sh (dash on Debian), so the quoting is POSIX single
# quotes, not bash's printf %q (whose $'...' form dash does not read): every value arrives
# verbatim, whatever it holds ($(...), backquotes, quotes, backslashes, newlines); nothing in it
# is executed when the file is sourced.

# canvm_quote WORD: WORD in single quotes, each ' written as '\''.
canvm_quote() {
    local s=${1//\'/\'\\\'\'}
    printf "'%s'" "$s"
}

# canvm_env_file: 'export NAME=VALUE' lines for the variables forwarded to the VM (PATH, HOME,
# LANG, CI, PYTHON*, SINS_*), one per line, values quoted with canvm_quote.
canvm_env_file() {
    local name
    for name in $(compgen -e); do
        [[ $name =~ ^(PATH|HOME|LANG|CI|PYTHON[A-Z0-9_]*|SINS_[A-Z0-9_]*)$ ]] || continue
        printf 'export %s=%s\n' "$name" "$(canvm_quote "${!name}")"
    done
}

# canvm_cmd_file ARGS...: the command as one line of quoted words, for `eval` in sh.
canvm_cmd_file() {
    local a sep=""
    for a in "$@"; do
        printf '%s%s' "$sep" "$(canvm_quote "$a")"
        sep=" "
    done
    printf '\n'
}
