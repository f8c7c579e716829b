"""Every program a test, script, benchmark or Makefile target runs is installed by `make deps`.

The tracked Python files under test/, bench/, scripts/, src/multi_arm_planner/ and tools/, the Makefile's recipes
(its variables expanded), tools/*.sh and the README's bash blocks (run by test_readme.py) are scanned for the
programs they start: the literal first element of a subprocess.run/Popen/check_output/check_call/call command (list
or string), shutil.which("..."), os.system/os.exec*, and the commands of shell text (`bash -c "..."`, recipes,
scripts). Each program is resolved with shutil.which and mapped to its Debian package with `dpkg -S`; that package
must be in every Debian root (Essential: yes, or a dependency of one) or in the dependency closure (Depends and
Pre-Depends, recursively, over dpkg's database of installed packages) of the PACKAGES that tools/install_deps.sh
installs. Programs of this package itself (its scripts, the workspace's relays) are fine.
"""
import ast
import os
import pathlib
import re
import shlex
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PYTHON_DIRS = ("test", "bench", "scripts", "src/multi_arm_planner", "tools")
SUBPROCESS_CALLS = {"run", "Popen", "check_output", "check_call", "call"}
SHELLS = {"bash", "sh"}
# The shell's own words: never a program to install.
SHELL_WORDS = set(subprocess.run(["bash", "-c", "compgen -b; compgen -k"], capture_output=True, text=True,
                                 check=True).stdout.split())
# Words after which the next word is a command again.
COMMAND_PREFIXES = {"then", "do", "else", "elif", "if", "while", "until", "!", "{", "time"}
# Words that start a construct whose next words are not commands (up to the next separator).
NON_COMMAND_CONSTRUCTS = {"for", "case", "select", "function"}
SEPARATORS = {";", "&&", "||", "|", "&", "(", ")", "\n", ";;", "|&"}
# Wrappers whose command line holds another program: (their options that take a value, how many words come
# before the program).
WRAPPERS = {"xvfb-run": ({"-n", "-s", "-e", "-f", "-p", "-w", "--server-num", "--server-args", "--error-file",
                          "--auth-file", "--xauth-protocol", "--wait"}, 0),
            "env": ({"-u", "--unset", "-C", "--chdir", "-S", "--split-string"}, 0),
            "timeout": ({"-s", "--signal", "-k", "--kill-after"}, 1),
            "exec": (set(), 0), "command": (set(), 0), "nohup": (set(), 0)}
CONTINUED = "\x01"


# --- where programs are called -----------------------------------------------------------------------------------
class Call:
    def __init__(self, program, where):
        self.program, self.where = program, where

    def __repr__(self):
        return f"{self.program} ({self.where})"


def shell_commands(text, where):
    """Calls of the commands in shell text (`where` is a function of the line number within `text`), except the
    shell's own words and the functions the text defines."""
    functions = set(re.findall(r"^\s*(?:function\s+)?([A-Za-z_][\w-]*)\s*\(\)", text, re.M))
    functions |= set(re.findall(r"^\s*function\s+([A-Za-z_][\w-]*)", text, re.M))
    text = re.sub(r"(^|[ \t;])#.*$", r"\1", text, flags=re.M)  # comments (a # inside a word is not one)
    # Array assignments, NAME=( words ... ): their words are data (kept as newlines, so line numbers hold).
    text = re.sub(r"\b[A-Za-z_]\w*\+?=\((.*?)\)", lambda m: "ARRAY=" + "\n" * m.group(1).count("\n"), text, flags=re.S)
    # A line continuation becomes a word of its own, CONTINUED, counted for the line numbers and otherwise skipped.
    text = text.replace("\\\n", f" {CONTINUED} ").replace("$(", " ( ").replace("`", " ; ")
    lexer = shlex.shlex(text, posix=True, punctuation_chars="();<>|&\n")
    lexer.whitespace = " \t\r"
    lexer.commenters = ""
    lexer.whitespace_split = True
    calls, expect_command, skip_to_separator, redirect = [], True, False, False
    wrapper, wrapper_arg, wrapper_operands = None, False, 0
    try:
        tokens = list(lexer)
    except ValueError as e:  # unbalanced quotes: not shell we can read
        raise AssertionError(f"{where(1)}: cannot parse shell text ({e})") from None
    next_line = 1
    for token in tokens:
        line, next_line = next_line, next_line + token.count("\n") + token.count(CONTINUED)
        if token == CONTINUED:
            continue
        if set(token) <= set("<>&") and set(token) & set("<>"):  # a redirection: its target is a file
            redirect = True
            continue
        if token in SEPARATORS or set(token) <= set(";&|()<>\n"):
            expect_command, skip_to_separator, wrapper, redirect = True, False, None, False
            continue
        if redirect:
            redirect = False
            continue
        if skip_to_separator:
            continue
        if wrapper is not None:  # the program a wrapper starts: past its options (and their values) and operands
            options_with_value, _ = WRAPPERS[wrapper]
            if wrapper_arg:
                wrapper_arg = False
            elif token.startswith("-"):
                wrapper_arg = token in options_with_value
            elif "=" not in token and wrapper_operands > 0:
                wrapper_operands -= 1
            elif "=" not in token:
                wrapper = None
                expect_command = True
            if wrapper is not None:
                continue
        if not expect_command:
            continue
        if token in COMMAND_PREFIXES:
            continue
        if token in NON_COMMAND_CONSTRUCTS:
            skip_to_separator = True
            continue
        if re.match(r"^[A-Za-z_][A-Za-z0-9_]*\+?=", token):  # VAR=value before the command
            continue
        expect_command = False
        if token in SHELL_WORDS or token in functions or any(c in token for c in "$*?[]{}\"'") or token.startswith("-"):
            continue
        calls.append(Call(token, where(line)))
        if token in WRAPPERS:
            wrapper, wrapper_arg, wrapper_operands = token, False, WRAPPERS[token][1]
    return calls


def _literal_text(node):
    """The text of a str constant or f-string (placeholders as `$_`, so no word holding one counts), else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "$_" for v in node.values)
    return None


def _call_name(func):
    """("subprocess", "run") for subprocess.run, (None, "run") for a bare run, else None."""
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        return func.value.id, func.attr
    if isinstance(func, ast.Name):
        return None, func.id
    return None


def python_calls(source, filename):
    """Calls of programs in Python source."""
    calls = []
    tree = ast.parse(source, filename)
    from_subprocess = {alias.asname or alias.name for node in ast.walk(tree)
                       if isinstance(node, ast.ImportFrom) and node.module == "subprocess" for alias in node.names}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        name = _call_name(node.func)
        if name is None:
            continue
        module, function = name
        where = f"{filename}:{node.lineno}"
        first = node.args[0]
        shell = any(k.arg == "shell" and isinstance(k.value, ast.Constant) and k.value.value for k in node.keywords)
        if (module, function) in {("os", "system"), ("os", "popen")} or (
                module == "subprocess" and function in SUBPROCESS_CALLS and shell):
            text = _literal_text(first)
            if text is not None:
                calls += shell_commands(text, lambda line, w=where: w)
        elif (module == "subprocess" and function in SUBPROCESS_CALLS) or (
                module is None and function in from_subprocess):
            calls += _argv_calls(first, where)
        elif module == "os" and function.startswith("exec") and len(node.args) >= 2:
            text = _literal_text(first)
            if text is not None:
                calls.append(Call(text, where))
        elif (module, function) == ("shutil", "which"):
            text = _literal_text(first)
            if text is not None and "$_" not in text:
                calls.append(Call(text, where))
    return calls


def _argv_calls(argv, where):
    if isinstance(argv, (ast.List, ast.Tuple)) and argv.elts:
        program = _literal_text(argv.elts[0])
        if program is None or "$_" in program:
            return []  # sys.executable, a variable: nothing literal to check
        words = [_literal_text(e) for e in argv.elts]
        calls = [Call(program, where)]
        if os.path.basename(program) in SHELLS and "-c" in words[1:-1]:
            script = words[words.index("-c", 1) + 1]
            if script is not None:
                calls += shell_commands(script, lambda line: where)
        elif program in WRAPPERS:
            calls += shell_commands(" ".join(shlex.quote(w) if w and "$_" not in w else "$_" for w in words),
                                    lambda line: where)[1:]
        return calls
    text = _literal_text(argv)
    if text is not None and "$_" not in text and " " not in text:
        return [Call(text, where)]
    return []


def makefile_calls(text, filename):
    """Calls of the Makefile's recipes, with the variables it defines expanded."""
    variables = dict(re.findall(r"^([A-Za-z_][A-Za-z0-9_]*)\s*[:?]?=\s*(.*)$", text, re.M))

    def expand(s, depth=0):
        if depth > 10:
            return s
        # make's own variables (CURDIR, ...) stay unexpanded: `$_NAME`, a word that is no literal program
        return re.sub(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)",
                      lambda m: expand(variables[m.group(1)], depth + 1) if m.group(1) in variables else
                      "$_" + m.group(1), s)

    calls, lines = [], text.split("\n")
    i = 0
    while i < len(lines):
        if not lines[i].startswith("\t"):
            i += 1
            continue
        start, recipe = i + 1, lines[i]
        while recipe.endswith("\\") and i + 1 < len(lines):
            i += 1
            recipe = recipe[:-1] + " " + lines[i]
        command = expand(recipe.strip().lstrip("@-+")).replace("$$", "$")
        calls += shell_commands(command, lambda line, s=start: f"{filename}:{s}")
        i += 1
    return calls


def readme_calls(text, filename):
    calls = []
    for m in re.finditer(r"^```bash\n(.*?)^```", text, re.M | re.S):
        first = text.count("\n", 0, m.start(1)) + 1
        calls += shell_commands(m.group(1), lambda line, f=first: f"{filename}:{f + line - 1}")
    return calls


def tracked_files():
    out = subprocess.run(["git", "ls-files", "-z", *PYTHON_DIRS, "Makefile", "README.md"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return [ROOT / p for p in out.split("\0") if p]


def is_python(path):
    if path.suffix == ".py":
        return True
    with open(path, "rb") as f:
        first = f.readline()
    return first.startswith(b"#!") and b"python" in first


def all_calls():
    calls = []
    for path in tracked_files():
        rel = str(path.relative_to(ROOT))
        text = path.read_text()
        if path.name == "Makefile":
            calls += makefile_calls(text, rel)
        elif path.name == "README.md":
            calls += readme_calls(text, rel)
        elif path.suffix == ".sh":
            calls += shell_commands(text, lambda line, r=rel: f"{r}:{line}")
        elif is_python(path):
            calls += python_calls(text, rel)
    return calls


# --- what provides them ------------------------------------------------------------------------------------------
def install_deps_packages():
    text = (ROOT / "tools" / "install_deps.sh").read_text()
    m = re.search(r"^PACKAGES=\((.*?)^\)", text, re.M | re.S)
    assert m, "tools/install_deps.sh has no PACKAGES=( ... ) list"
    return re.sub(r"#.*", "", m.group(1)).split()


def installed_packages():
    """{package: {"essential": bool, "depends": [[alternative, ...], ...], "provides": [name, ...]}} of dpkg's
    installed packages (Depends and Pre-Depends together; versions and architecture qualifiers dropped)."""
    out = subprocess.run(["dpkg-query", "-W", "-f",
                          "${db:Status-Abbrev}\t${Package}\t${Essential}\t${Depends}\t${Pre-Depends}\t${Provides}\n"],
                         capture_output=True, text=True, check=True).stdout
    db = {}
    for line in out.splitlines():
        status, package, essential, depends, pre_depends, provides = line.split("\t")
        if not status.startswith("ii"):
            continue
        entry = db.setdefault(package, {"essential": False, "depends": [], "provides": []})
        entry["essential"] |= essential == "yes"
        entry["depends"] += parse_relations(", ".join(r for r in (depends, pre_depends) if r))
        entry["provides"] += [alternatives[0] for alternatives in parse_relations(provides)]
    return db


def parse_relations(field):
    """"a (>= 1), b:any | c" -> [["a"], ["b", "c"]]."""
    return [[re.sub(r"\(.*?\)|\[.*?\]|<.*?>", "", alt).strip().split(":")[0] for alt in rel.split("|")]
            for rel in field.split(",") if rel.strip()]


def closure(roots, db):
    """The installed packages `roots` pull in: each dependency's first installed alternative, a virtual name by
    the installed packages that provide it."""
    providers = {}
    for package, entry in db.items():
        for name in entry["provides"]:
            providers.setdefault(name, []).append(package)
    found, todo = set(), list(roots)
    while todo:
        package = todo.pop()
        if package in found:
            continue
        found.add(package)
        for alternatives in db.get(package, {}).get("depends", []):
            for alt in alternatives:
                chosen = [alt] if alt in db else providers.get(alt, [])
                if chosen:
                    todo += chosen
                    break
    return found


def _dpkg_names(path):
    """The names dpkg may know `path` by: as given and with links followed, each also usr-merged the other way."""
    names = []
    for p in dict.fromkeys((path, os.path.realpath(path))):
        names.append(p)
        for merged, split in (("/usr/bin/", "/bin/"), ("/usr/sbin/", "/sbin/")):
            if p.startswith(merged):
                names.append(split + p[len(merged):])
            elif p.startswith(split):
                names.append(merged + p[len(split):])
    return names


def owning_packages(paths):
    """{path: the Debian package that installed it} for the paths dpkg knows (one dpkg-query for all)."""
    names = {name: path for path in paths for name in reversed(_dpkg_names(path))}
    if not names:
        return {}
    out = subprocess.run(["dpkg-query", "-S", *names], capture_output=True, text=True).stdout  # exit 1: some unknown
    owners = {}
    for line in out.splitlines():
        if line.startswith("diversion by"):
            continue
        packages, _, owned = line.rpartition(": ")
        if owned in names:
            owners[names[owned]] = packages.split(",")[0].strip().split(":")[0]
    return owners


def unprovided(calls, available, root=ROOT):
    """One message per call of a program that nothing in `available` (package names) installs."""
    problems, resolved = [], []
    for call in calls:
        program = call.program
        if "/" in program and not os.path.isabs(program):
            if not (root / program).exists():  # else this package's own file, by its path in the repository
                problems.append(f"{program} (called at {call.where}) does not exist")
            continue
        path = shutil.which(program)
        if path is None:
            problems.append(f"{program} (called at {call.where}) is not installed: add the Debian package that "
                            "provides it to PACKAGES in tools/install_deps.sh")
        elif not os.path.realpath(path).startswith(str(root) + os.sep):  # else ours, or a relay in root/.ws
            resolved.append((call, path))
    owners = owning_packages({path for _, path in resolved})
    for call, path in resolved:
        package = owners.get(path)
        if package is None:
            problems.append(f"{call.program} (called at {call.where}) is {path}, which no Debian package installed")
        elif package not in available:
            problems.append(f"{call.program} (called at {call.where}) comes from the Debian package {package}, "
                            "which tools/install_deps.sh does not install (add it to PACKAGES)")
    return problems


def in_every_root(db):
    """Essential packages and what they depend on: present in every Debian root."""
    return closure([p for p, entry in db.items() if entry["essential"]], db)


@pytest.fixture(scope="module")
def db():
    return installed_packages()


# --- tests -------------------------------------------------------------------------------------------------------
def test_every_program_called_is_installed_by_install_deps(db):
    calls = all_calls()
    assert len({c.program for c in calls}) > 10, f"the scanner found too little to be working: {calls}"
    available = in_every_root(db) | closure(install_deps_packages(), db)
    problems = unprovided(calls, available)
    assert not problems, "\n".join(problems)


def test_install_deps_lists_only_known_packages(db):
    missing = [p for p in install_deps_packages() if p not in db]
    assert not missing, f"PACKAGES in tools/install_deps.sh names packages that are not installed here: {missing}"


def test_a_call_of_ss_without_iproute2_is_reported(db):
    # test_security.py used to call `ss`, which only iproute2 installs and no fresh root has.
    snippet = 'import subprocess\n\nout = subprocess.run(["ss", "-ltnH"], capture_output=True).stdout\n'
    calls = python_calls(snippet, "snippet.py")
    assert [(c.program, c.where) for c in calls] == [("ss", "snippet.py:3")]
    available = in_every_root(db) | closure(["python3"], db)
    assert "iproute2" not in available
    problems = unprovided(calls, available)
    assert len(problems) == 1 and problems[0].startswith("ss (called at snippet.py:3)"), problems
    program = calls[0].program  # not a literal: this probe is no call of ss to check
    if shutil.which(program):
        assert "the Debian package iproute2" in problems[0]
    else:  # a root without it: reported as not installed at all
        assert "is not installed" in problems[0]


def test_the_scanner_finds_programs_in_every_kind_of_call():
    snippet = "\n".join([
        "import os, shutil, subprocess",
        "from subprocess import Popen",
        'subprocess.check_call(["bash", "-c", f"source {setup} && rostopic list | grep -q x"])',
        'subprocess.check_output("xauth list", shell=True)',
        'os.system("LIBGL=1 xvfb-run -a -s \'-screen 0 8x8x24\' rviz -d x.rviz")',
        'shutil.which("Xvfb")',
        'Popen(["timeout", "5", "roscore"])',
        'subprocess.run([sys.executable, "-m", "pytest"])',  # the interpreter itself: nothing to check
        'subprocess.run(cmd)',
    ])
    found = [(c.program, c.where) for c in python_calls(snippet, "s.py")]
    assert sorted(found) == sorted([("bash", "s.py:3"), ("rostopic", "s.py:3"), ("grep", "s.py:3"),
                                    ("xauth", "s.py:4"), ("xvfb-run", "s.py:5"), ("rviz", "s.py:5"),
                                    ("Xvfb", "s.py:6"), ("timeout", "s.py:7"), ("roscore", "s.py:7")])


def test_the_scanner_reads_makefile_recipes_and_shell_scripts():
    makefile = "CATKIN := catkin_make -C $(WS)\nSOURCE := source x\n\nbuild: deps\n\t$(SOURCE) && $(CATKIN) \\\n" \
               "\t  run_tests\n\t@ss -ltn 2>&1 | tail -n 3 > out  # ss\n\t$(PYTHON) x.py\n"
    found = [(c.program, c.where) for c in makefile_calls(makefile, "Makefile")]
    assert found == [("catkin_make", "Makefile:5"), ("ss", "Makefile:7"), ("tail", "Makefile:7")]
    script = 'usage() { echo x; }\nfor p in a b; do\n  if ! dpkg-query -W "$p"; then\n    missing+=("$p")\n' \
             '  fi\ndone\nx=$(readlink -f y)\ncase "$1" in\n  -h) usage ;;\nesac\n[ -x z ] && apt-get install -y "$p"\n'
    found = [(c.program, c.where) for c in shell_commands(script, lambda line: f"t.sh:{line}")]
    assert found == [("dpkg-query", "t.sh:3"), ("readlink", "t.sh:7"), ("apt-get", "t.sh:11")]


def test_closure_follows_alternatives_and_virtual_packages():
    db = {"app": {"essential": False, "depends": [["absent", "backend"], ["awk"]], "provides": []},
          "backend": {"essential": False, "depends": [["libc"]], "provides": []},
          "mawk": {"essential": False, "depends": [], "provides": ["awk"]},
          "libc": {"essential": True, "depends": [], "provides": []},
          "unrelated": {"essential": False, "depends": [], "provides": []}}
    assert closure(["app"], db) == {"app", "backend", "mawk", "libc"}
    assert parse_relations("libc6 (>= 2.34), python3:any | python3-minimal, awk [amd64]") == [
        ["libc6"], ["python3", "python3-minimal"], ["awk"]]
