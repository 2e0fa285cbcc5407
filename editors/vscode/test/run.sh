#!/usr/bin/env bash
# The armscript VS Code extension's tests, in plain node (no VS Code):
# installs the locked packages (npm ci), then tests the TextMate grammars on
# their fixtures and on every shipped script (test/grammar.test.js) and the
# client's handling of the `arm` executable (test/extension.test.js).
# Exits non-zero when any check fails.
set -euo pipefail
cd "$(dirname "$0")/.."
now() { node -e 'console.log(Date.now())'; }
start=$(now)
echo "editors/vscode: npm ci"
npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
node test/grammar.test.js
node test/extension.test.js
echo "editors/vscode: all tests passed in $(($(now) - start)) ms, npm ci included"
