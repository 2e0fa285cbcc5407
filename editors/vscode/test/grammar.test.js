#!/usr/bin/env node
// The TextMate grammars of the armscript extension, tested with the
// libraries VS Code itself tokenises with (vscode-textmate, vscode-oniguruma),
// in plain node:
//
// 1. package.json wires the languages, grammars and configuration files that
//    exist, and language-configuration.json says what it should.
// 2. The grammar's word lists are the language's: the statement table's
//    command names, parameters, positional words and sensors (the Rust file
//    that holds `pub static STATEMENTS`), the keywords of grammar/arm.pest and
//    the built-in functions (`Builtin::ALL`), each with the scope it should get.
// 3. test/fixture.arm and test/fixture.rhai: hand-picked lines with the scopes
//    expected at marked columns (comment lines with carets, see the fixture).
// 4. Every shipped script (scripts/*.arm, tests/data/ok/*.arm, the ```arm
//    blocks of docs/*.md, scripts/lib/*.rhai) tokenises without an error, a
//    log line or a stop, ends with no region left open, and is scoped as an
//    independent lexer that follows grammar/arm.pest (pestLex below) reads
//    it: comments, strings, keywords, numbers, commands, parameters, sensors,
//    bindings, and exactly the characters of each `rhai { … }` block's inside
//    as embedded Rhai, nothing before or after (PEST_CASES adds Rhai blocks
//    no script has). tests/data/errors/*.arm and the docs' `fails` blocks
//    need only tokenise.
// 5. Broken copies of the grammars (no comment rule, no balanced Rhai braces,
//    no exponents, a command missing, no string escapes) must fail those
//    checks: the checks can fail.
//
// It reads, outside editors/vscode and without writing anything: src/**/*.rs
// (the tables: the file of each is found by its contents and printed),
// grammar/arm.pest, scripts/*.arm, scripts/lib/*.rhai, tests/data/ok/*.arm,
// tests/data/errors/*.arm and docs/*.md. Prints what it checked; exits 1 on
// any failure.
'use strict';

const fs = require('fs');
const path = require('path');
const tm = require('vscode-textmate');
const onig = require('vscode-oniguruma');

const HERE = path.resolve(__dirname, '..'); // editors/vscode
const REPO = path.resolve(HERE, '..', '..');
const rel = (p) => path.relative(REPO, p);
const read = (p) => fs.readFileSync(p, 'utf8');

// ---------------------------------------------------------------- harness

/** Collects checks; each failure is a message. */
class Checks {
  constructor() {
    this.count = 0;
    this.failures = [];
  }
  ok(cond, message) {
    this.count++;
    if (!cond) this.failures.push(typeof message === 'function' ? message() : message);
    return !!cond;
  }
}

/** `scope` is `sel` or a scope under it (`keyword` matches keyword.control.x). */
const matches = (scope, sel) => scope === sel || scope.startsWith(sel + '.');
// Tokens share one scopes array across their characters: remember answers per array.
const scopeMemo = new WeakMap();
function hasScope(scopes, sel) {
  let memo = scopeMemo.get(scopes);
  if (!memo) scopeMemo.set(scopes, (memo = new Map()));
  let v = memo.get(sel);
  if (v === undefined) memo.set(sel, (v = scopes.some((s) => matches(s, sel))));
  return v;
}

// Scopes that text inside a comment or string must never get.
const NOT_IN_TEXT = ['keyword', 'storage', 'support', 'entity', 'variable', 'constant.numeric', 'constant.language', 'invalid'];

// ---------------------------------------------------------------- grammars

async function loadOnig() {
  const wasm = fs.readFileSync(path.join(path.dirname(require.resolve('vscode-oniguruma')), 'onig.wasm'));
  await onig.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  return {
    createOnigScanner: (patterns) => new onig.OnigScanner(patterns),
    createOnigString: (s) => new onig.OnigString(s),
  };
}

/** A registry over raw grammars by scope name (objects, so tests can break copies). */
function registry(onigLib, raw) {
  return new tm.Registry({
    onigLib: Promise.resolve(onigLib),
    loadGrammar: async (scopeName) => {
      const g = raw[scopeName];
      return g ? tm.parseRawGrammar(JSON.stringify(g), `${scopeName}.json`) : null;
    },
  });
}

/**
 * Tokenise a document line by line as VS Code does. Lines split at pest's
 * NEWLINE (\n, \r\n, \r). Returns the lines with their tokens, the offset
 * where each starts, what vscode-textmate logged, errors thrown, lines where
 * it stopped early, and the depth of the rule stack at the end (1: nothing
 * left open).
 */
function tokenize(grammar, text) {
  const lines = [];
  const re = /\r\n|\r|\n/g;
  let start = 0;
  let m;
  while ((m = re.exec(text))) {
    lines.push({ start, text: text.slice(start, m.index) });
    start = m.index + m[0].length;
  }
  lines.push({ start, text: text.slice(start) });
  const logged = [];
  const saved = { log: console.log, error: console.error, warn: console.warn };
  console.log = console.error = console.warn = (...a) => logged.push(a.join(' '));
  let stack = tm.INITIAL;
  const errors = [];
  const stopped = [];
  try {
    for (const [i, line] of lines.entries()) {
      try {
        const r = grammar.tokenizeLine(line.text, stack, 0);
        line.tokens = r.tokens;
        if (r.stoppedEarly) stopped.push(i + 1);
        stack = r.ruleStack;
      } catch (e) {
        errors.push(`line ${i + 1}: ${e.message}`);
        line.tokens = [];
      }
    }
  } finally {
    Object.assign(console, saved);
  }
  return { lines, logged, errors, stopped, depth: stack.depth };
}

/** The scopes of the character at `col` of a tokenised line. */
function scopesAt(line, col) {
  const t = line.tokens.find((t) => t.startIndex <= col && col < t.endIndex);
  return t ? t.scopes : [];
}

/** Per character of the document, its scopes (null for line breaks). */
function charScopes(doc, length) {
  const out = new Array(length).fill(null);
  for (const line of doc.lines) {
    for (const t of line.tokens) {
      for (let c = t.startIndex; c < Math.min(t.endIndex, line.text.length); c++) out[line.start + c] = t.scopes;
    }
  }
  return out;
}

function lineCol(text, offset) {
  const before = text.slice(0, offset);
  const line = before.split(/\r\n|\r|\n/).length;
  const col = offset - Math.max(before.lastIndexOf('\n'), before.lastIndexOf('\r')) - 1;
  return `${line}:${col + 1}`;
}

// ---------------------------------------------------------------- the language's own tables

/** The Rust source file under src/ whose text matches `re` (the code is being moved about). */
function findSource(re, what) {
  const files = [];
  const walk = (d) => {
    for (const e of fs.readdirSync(d, { withFileTypes: true })) {
      const p = path.join(d, e.name);
      if (e.isDirectory()) walk(p);
      else if (e.name.endsWith('.rs')) files.push(p);
    }
  };
  walk(path.join(REPO, 'src'));
  const hits = files.filter((f) => re.test(read(f)));
  if (hits.length !== 1) {
    throw new Error(`expected one file under src/ with ${what} (${re}), found ${hits.length}: update grammar.test.js`);
  }
  return hits[0];
}

/** The text of a Rust item from `start` (a regex) to its closing `];`. */
function rustSlice(text, start) {
  const m = start.exec(text);
  if (!m) throw new Error(`no ${start} in the source`);
  const end = text.indexOf('\n];', m.index);
  return text.slice(m.index, end < 0 ? undefined : end);
}

function languageTables() {
  const pest = read(path.join(REPO, 'grammar', 'arm.pest'));
  const kwRule = /^keyword\s*=\s*@\{([\s\S]*?)\}/m.exec(pest);
  if (!kwRule) throw new Error('grammar/arm.pest has no `keyword` rule');
  // The rule groups its words by first letter (&('a'..'f') ~ ("and" | …)),
  // so it is read, without the groups' lookaheads, as a pattern of
  // literals, sequences and choices, and the words are the `kw_NAME`
  // rules' that it matches.
  const pattern = kwRule[1]
    .replace(/\/\/.*$/gm, '')
    .replace(/&\('[a-z]'\.\.'[a-z]'\)/g, '')
    .replace(/\bword_end\b/g, '$')
    .replace(/"([a-z_]+)"/g, '$1')
    .replace(/[~\s]/g, '');
  if (/[^a-z_|()$]/.test(pattern)) throw new Error(`grammar/arm.pest's keyword rule is not literals, ~ and |: ${pattern}`);
  const matches = new RegExp(`^(?:${pattern})`);
  const keywords = [...pest.matchAll(/^kw_[a-z_]+\s*=\s*@\{\s*"([a-z_]+)"\s*~\s*word_end\s*\}/gm)]
    .map((m) => m[1])
    .filter((w) => matches.test(w));
  if (keywords.length === 0) throw new Error('grammar/arm.pest: no keyword found');

  // The table holds every statement; the point statements (its last
  // entries, lang.rs's POINTS) are taken out below, as pointWords.
  const stmtFile = findSource(/static TABLE: \[StatementSpec\b/, 'the statement table');
  const stmtText = read(stmtFile);
  const table = rustSlice(stmtText, /static TABLE: \[StatementSpec\b/);
  let commands = [];
  for (const block of table.split(/StatementSpec\s*\{/).slice(1)) {
    const name = /name:\s*"([a-z_]+)"/.exec(block);
    if (!name) continue;
    // A positional value (`speed 10`) is a ParamSpec too, but not a `key=`.
    const named = block.split(/params:\s*&\[/)[1] || '';
    const params = [...named.matchAll(/\b(?:p|req)\(\s*"([a-z_]+)"/g)].map((m) => m[1]);
    const words = [];
    for (const w of block.matchAll(/Positional::(?:Word|OptWord)\(&\[([^\]]*)\]\)/g)) {
      words.push(...[...w[1].matchAll(/"([a-z_]+)"/g)].map((m) => m[1]));
    }
    commands.push({ name: name[1], params, words });
  }
  const sensorFile = findSource(/pub static SENSORS\b/, 'the sensor table');
  const sensors = [...rustSlice(read(sensorFile), /pub static SENSORS\b/).matchAll(/name:\s*"([a-z_]+)"/g)].map((m) => m[1]);

  const builtinFile = findSource(/\(Builtin::\w+,\s*"[a-z0-9_]+"/, 'the built-in functions');
  const builtins = [...read(builtinFile).matchAll(/\(\s*Builtin::\w+,\s*"([a-z0-9_]+)"/g)].map((m) => m[1]);
  const definedFile = findSource(/name\.name == "defined"/, '`defined(name)` compiled');
  builtins.push('defined');

  // The keyword statements outside pest's keywords: the points' words.
  const usageFile = findSource(/pub static KEYWORD_USAGE\b/, 'the keyword statements');
  const usage = rustSlice(read(usageFile), /pub static KEYWORD_USAGE\b/);
  const pointWords = [...usage.matchAll(/\(\s*"([a-z_]+)",/g)].map((m) => m[1]).filter((w) => !keywords.includes(w));
  commands = commands.filter((c) => !pointWords.includes(c.name));

  return {
    keywords,
    commands,
    sensors,
    builtins,
    pointWords,
    files: [stmtFile, sensorFile, builtinFile, definedFile, usageFile].map(rel),
  };
}

// The scope each keyword of grammar/arm.pest gets, and a line it is seen in
// (`@` marks where).
const KEYWORD_SCOPES = {
  let: ['storage.type.let.armscript', '@let x = 1'],
  param: ['storage.type.param.armscript', '@param p = 1'],
  if: ['keyword.control.conditional.armscript', '@if a { home }'],
  else: ['keyword.control.conditional.armscript', '} @else {'],
  repeat: ['keyword.control.loop.armscript', '@repeat 2 { home }'],
  while: ['keyword.control.loop.armscript', '@while a { home }'],
  until: ['keyword.control.until.armscript', 'grip @until touch'],
  and: ['keyword.operator.logical.armscript', 'print a @and b'],
  or: ['keyword.operator.logical.armscript', 'print a @or b'],
  not: ['keyword.operator.logical.armscript', 'print @not a'],
  true: ['constant.language.boolean.armscript', 'let t = @true'],
  false: ['constant.language.boolean.armscript', 'let f = @false'],
  print: ['keyword.other.print.armscript', '@print 1, 2'],
  report: ['keyword.other.report.armscript', '@report x=1'],
  rhai: ['keyword.other.rhai.armscript', '@rhai { }'],
  use: ['keyword.control.import.armscript', '@use "lib.rhai"'],
  for: ['keyword.control.loop.armscript', '@for i = 1 to 3 { home }'],
  break: ['keyword.control.flow.armscript', 'if a { @break }'],
  continue: ['keyword.control.flow.armscript', 'if a { @continue }'],
  def: ['storage.type.function.armscript', '@def lift(dz) {'],
  return: ['keyword.control.flow.armscript', '@return 1'],
};

/** The words of the first `(a|b|c)` group in a grammar rule's regex. */
function alternation(regex) {
  const m = /\(((?:[a-z0-9_]+\|)+[a-z0-9_]+)\)/.exec(regex);
  return m ? m[1].split('|') : [];
}

function checkTables(c, grammar, raw, tables) {
  const line = (text) => tokenize(grammar, text).lines[0];
  // `@` marks the column checked in a sample line.
  const at = (sample, sel, want = true) => {
    const col = sample.indexOf('@');
    const text = sample.replace('@', '');
    const s = scopesAt(line(text), col);
    c.ok(hasScope(s, sel) === want, () => `\`${text}\` column ${col + 1}: should ${want ? '' : 'not '}be ${sel}; has ${s.join(' ')}`);
  };
  const repo = raw['source.armscript'].repository;

  // Keywords: the table above and grammar/arm.pest name the same words.
  const known = Object.keys(KEYWORD_SCOPES);
  for (const k of tables.keywords) c.ok(known.includes(k), `grammar/arm.pest has keyword \`${k}\` that grammar.test.js (and the grammar?) does not know`);
  for (const k of known) c.ok(tables.keywords.includes(k), `\`${k}\` is no longer a keyword in grammar/arm.pest`);
  for (const k of tables.keywords) {
    if (!KEYWORD_SCOPES[k]) continue;
    const [scope, sample] = KEYWORD_SCOPES[k];
    at(sample, scope);
    // A keyword is a whole word: `${k}x` is a name.
    at(`print @${k}x`, 'variable.other.armscript');
  }

  // Commands: the grammar's list is the statement table's.
  const names = tables.commands.map((s) => s.name);
  const listed = alternation(repo.command.match);
  c.ok(
    JSON.stringify([...listed].sort()) === JSON.stringify([...names].sort()),
    `the grammar's commands (${listed.join(' ')}) are not the statement table's (${names.join(' ')})`,
  );
  for (const cmd of tables.commands) {
    const cmdScope = 'support.function.command.armscript';
    at(`@${cmd.name}`, cmdScope);
    at(`  @${cmd.name} # indented`, cmdScope);
    at(`if a { @${cmd.name} }`, cmdScope);
    at(`home; @${cmd.name}`, cmdScope);
    // Not a statement: a name in an expression, assigned to, or longer.
    at(`print @${cmd.name}`, cmdScope, false);
    at(`@${cmd.name} = 3`, cmdScope, false);
    at(`@${cmd.name}=3`, cmdScope, false);
    at(`@${cmd.name}s`, cmdScope, false);
    at(`# @${cmd.name}`, cmdScope, false);
    for (const p of cmd.params) {
      at(`${cmd.name} @${p}=1`, 'variable.parameter.armscript');
      at(`${cmd.name} ${p}@=1`, 'punctuation.separator.key-value.armscript');
      at(`${cmd.name} ${p}=@1`, 'constant.numeric.armscript');
      // With a space after `=` it is no key=value pair (named_key).
      at(`${cmd.name} x @${p} = 1`, 'variable.parameter.armscript', false);
    }
    for (const w of cmd.words) at(`${cmd.name} @${w}`, 'constant.language.word.armscript');
  }

  // The points' statements: the grammar's words are lang.rs's.
  const pointListed = repo.point.patterns.flatMap((p) => (/\(([a-z_|]+)\)/.exec(p.match) || ['', ''])[1].split('|'));
  c.ok(
    JSON.stringify([...pointListed].sort()) === JSON.stringify([...tables.pointWords].sort()),
    `the grammar's point statements (${pointListed.join(' ')}) are not lang.rs's (${tables.pointWords.join(' ')})`,
  );
  for (const w of tables.pointWords) {
    at(`@${w} a`, 'support.function.command.armscript');
    at(`home; @${w} a`, 'support.function.command.armscript');
    at(`print @${w}`, 'support.function.command.armscript', false);
    at(`@${w} = 3`, 'support.function.command.armscript', false);
  }
  at('point @a waist=10 shoulder=45 elbow=45', 'entity.name.variable.point.armscript');
  at('here @b', 'entity.name.variable.point.armscript');
  at('goto @b', 'variable.other.point.armscript');
  // A procedure's name where it is defined; a call elsewhere.
  at('def @lift(dz) {', 'entity.name.function.definition.armscript');
  at('@lift(2)', 'entity.name.function.call.armscript');
  // `for`'s own words, and the same words as parameters elsewhere.
  at('for @i = 1 to 3 {', 'entity.name.variable.loop.armscript');
  at('for i = 1 @to 3 step 1 {', 'keyword.control.loop.armscript');
  at('for i = 1 to 9 @step 2 {', 'keyword.control.loop.armscript');
  at('for x @in [1, 2] {', 'keyword.control.loop.armscript');
  at('hmove dx=5 @to=40', 'variable.parameter.armscript');
  at('sweep @step=0.8', 'variable.parameter.armscript');
  at('for i = 1 to 3 { hmove dx=5 @to=40 }', 'variable.parameter.armscript');

  // Sensors: the grammar's list is the table's; named in conditions, not as fields.
  const sensorList = alternation(repo.sensor.match);
  c.ok(
    JSON.stringify([...sensorList].sort()) === JSON.stringify([...tables.sensors].sort()),
    `the grammar's sensors (${sensorList.join(' ')}) are not the table's (${tables.sensors.join(' ')})`,
  );
  for (const s of tables.sensors) {
    at(`hmove dx=5 max=10 until @${s}`, 'variable.language.sensor.armscript');
    at(`if not @${s} { home }`, 'variable.language.sensor.armscript');
    at(`print r.@${s}`, 'variable.language.sensor.armscript', false);
    at(`print @${s}_2`, 'variable.language.sensor.armscript', false);
    at(`print "@${s}"`, 'variable.language.sensor.armscript', false);
  }

  // Built-in functions.
  const builtinList = alternation(repo['builtin-call'].match);
  c.ok(
    JSON.stringify([...builtinList].sort()) === JSON.stringify([...tables.builtins].sort()),
    `the grammar's built-in functions (${builtinList.join(' ')}) are not the language's (${tables.builtins.join(' ')})`,
  );
  for (const b of tables.builtins) at(`print @${b}(1)`, 'support.function.builtin.armscript');
  at('print @find_edges(p, 25)', 'entity.name.function.call.armscript');

  // Errors the parser reports are marked.
  at('hmove z@= dx=5', 'invalid.illegal.missing-value.armscript');
  at('hmove dx=@10mm count=1', 'invalid.illegal.numeric.armscript');
  at('turn @4.1.2', 'invalid.illegal.numeric.armscript');
  at('print "never @closed', 'string.quoted.double.armscript');
  // A string ends with its line (pest's string does not cross a line break
  // unless a backslash escapes it).
  const twoLines = (text) => tokenize(grammar, text).lines[1];
  const after = scopesAt(twoLines('print "never closed\nhome'), 0);
  c.ok(hasScope(after, 'support.function.command.armscript') && !hasScope(after, 'string'), `an unclosed string runs past its line: ${after.join(' ')}`);
  const escaped = scopesAt(twoLines('print "two \\\nlines"'), 0);
  c.ok(hasScope(escaped, 'string.quoted.double.armscript'), `an escaped line break should carry the string on to the next line: ${escaped.join(' ')}`);
  // `-` is part of a number only where nothing it could subtract from stands right before it.
  at('print a@-5', 'keyword.operator.arithmetic.armscript');
  at('print xs[1]@-5', 'keyword.operator.arithmetic.armscript');
  at('hmove z=@-10', 'constant.numeric.armscript');
  at('print (@-5)', 'constant.numeric.armscript');
}

// ---------------------------------------------------------------- fixtures

/**
 * Assertions in a fixture: a comment line (`#` or `//`) whose text starts
 * with carets or `<-` checks the line above it that is not an assertion.
 * `^` marks its own column; `<-` column 0, `<--` columns 0-1, and so on.
 * Then scopes that each marked column must have and, after ` - `, scopes
 * none may have.
 */
function fixtureAssertions(text) {
  const lines = text.split(/\r\n|\r|\n/);
  const out = [];
  let target = -1;
  for (const [i, l] of lines.entries()) {
    const m = /^(\s*(?:#|\/\/)\s*)(\^+|<-+)\s+(.*)$/.exec(l);
    if (!m) {
      target = i;
      continue;
    }
    const cols = [];
    if (m[2][0] === '^') for (let k = 0; k < m[2].length; k++) cols.push(m[1].length + k);
    else for (let k = 0; k < m[2].length - 1; k++) cols.push(k);
    const [pos, neg = ''] = m[3].split(/\s+-\s+/);
    out.push({
      line: i,
      target,
      cols,
      want: pos.split(/\s+/).filter(Boolean),
      not: neg.split(/\s+/).filter(Boolean),
    });
  }
  return out;
}

function checkFixture(c, grammar, file) {
  const text = read(file);
  const doc = tokenize(grammar, text);
  const asserts = fixtureAssertions(text);
  c.ok(asserts.length > 0, `${rel(file)} has no assertions`);
  c.ok(doc.depth === 1, `${rel(file)}: a region is still open at the end (stack depth ${doc.depth})`);
  for (const a of asserts) {
    const where = `${rel(file)}:${a.line + 1}`;
    if (!c.ok(a.target >= 0, `${where}: an assertion with no line above it`)) continue;
    const line = doc.lines[a.target];
    for (const col of a.cols) {
      const s = scopesAt(line, col);
      const ch = JSON.stringify(line.text[col] ?? '');
      for (const w of a.want) c.ok(hasScope(s, w), `${where}: column ${col + 1} (${ch}) of line ${a.target + 1} should be ${w}; has ${s.join(' ')}`);
      for (const n of a.not) c.ok(!hasScope(s, n), `${where}: column ${col + 1} (${ch}) of line ${a.target + 1} should not be ${n}; has ${s.join(' ')}`);
    }
  }
  return { asserts: asserts.length, lines: doc.lines.length };
}

// ---------------------------------------------------------------- an independent reading, after grammar/arm.pest

const isNl = (ch) => ch === '\n' || ch === '\r';

/**
 * rhai_code from `i` to the `}` that closes it, as pest matches it: strings,
 * back-ticked strings and comments skipped (an unclosed one is a plain
 * character), braces nested. Records the strings and comments it skips.
 * Returns the index of the closing `}`, or -1. With `top`, a stray `}` is
 * passed over (a whole .rhai file).
 */
function rhaiCode(t, i, spans, top = false) {
  const n = t.length;
  while (i < n) {
    const ch = t[i];
    if (ch === '"') {
      let j = i + 1;
      while (j < n && t[j] !== '"') j += t[j] === '\\' ? 2 : 1;
      if (j < n) {
        spans.push({ kind: 'rhai-string', start: i, end: j + 1 });
        i = j + 1;
        continue;
      }
    } else if (ch === '`') {
      const j = t.indexOf('`', i + 1);
      if (j >= 0) {
        spans.push({ kind: 'rhai-string', start: i, end: j + 1 });
        i = j + 1;
        continue;
      }
    } else if (t.startsWith('//', i)) {
      let j = i;
      while (j < n && !isNl(t[j])) j++;
      spans.push({ kind: 'rhai-comment', start: i, end: j });
      i = j;
      continue;
    } else if (t.startsWith('/*', i)) {
      const j = t.indexOf('*/', i + 2);
      if (j >= 0) {
        spans.push({ kind: 'rhai-comment', start: i, end: j + 2 });
        i = j + 2;
        continue;
      }
    } else if (ch === '{') {
      const j = rhaiCode(t, i + 1, spans);
      if (j < 0) return -1;
      i = j + 1;
      continue;
    } else if (ch === '}') {
      if (!top) return i;
    }
    i++;
  }
  return top ? n : -1;
}

/**
 * Read a .arm document the way grammar/arm.pest does, as far as highlighting
 * cares: spans of comments, strings, numbers, keywords, names by role, and
 * the inside of rhai blocks.
 */
function pestLex(t, tables) {
  const keywords = tables.keywords;
  const spans = [];
  let inFor = false; // in a `for`'s head, where `to`, `step` and `in` are words
  const n = t.length;
  let i = 0;
  let stmtStart = true; // the next token starts a statement
  let prev = null; // the previous token, as far as it matters
  const push = (kind, start, end, extra = {}) => spans.push({ kind, start, end, ...extra });
  while (i < n) {
    const ch = t[i];
    if (ch === ' ' || ch === '\t') {
      i++;
    } else if (ch === '\\' && isNl(t[i + 1])) {
      i += t[i + 1] === '\r' && t[i + 2] === '\n' ? 3 : 2; // WHITESPACE: the statement goes on
    } else if (isNl(ch)) {
      i++;
      stmtStart = true;
      prev = null;
      inFor = false;
    } else if (ch === '#') {
      let j = i;
      while (j < n && !isNl(t[j])) j++;
      push('comment', i, j);
      i = j;
    } else if (ch === '"') {
      let j = i + 1;
      while (j < n && t[j] !== '"' && !isNl(t[j])) j += t[j] === '\\' ? 2 : 1;
      const end = t[j] === '"' ? j + 1 : Math.min(j, n);
      push('string', i, end);
      i = end;
      stmtStart = false;
      prev = 'value';
    } else if (/[A-Za-z_]/.test(ch)) {
      let j = i;
      while (j < n && /[A-Za-z0-9_]/.test(t[j])) j++;
      const w = t.slice(i, j);
      if (w === 'rhai') {
        push('keyword', i, j, { word: w });
        let k = j;
        for (;;) {
          if (t[k] === ' ' || t[k] === '\t' || t[k] === '\r') k++;
          else if (t[k] === '\\' && isNl(t[k + 1])) k += 2;
          else break;
        }
        if (t[k] === '{') {
          const inner = [];
          const close = rhaiCode(t, k + 1, inner);
          if (close >= 0) {
            push('rhai-open', k, k + 1);
            push('rhai', k + 1, close);
            spans.push(...inner);
            push('rhai-close', close, close + 1);
            i = close + 1;
            stmtStart = false;
            prev = 'value';
            continue;
          }
        }
        i = j;
        stmtStart = false;
        prev = w;
        continue;
      }
      if (keywords.includes(w)) {
        push('keyword', i, j, { word: w });
        prev = w;
        if (w === 'for') inFor = true;
      } else if (inFor && prev !== 'for' && ['to', 'step', 'in'].includes(w) && t[j] !== '=') {
        push('for-word', i, j, { word: w });
        prev = w;
      } else {
        let kind;
        const pointWord = stmtStart && tables.pointWords.includes(w);
        if (stmtStart) kind = /^[ \t]*=(?!=)/.test(t.slice(j, j + 40)) ? 'assign' : 'command';
        else if (prev === 'let' || prev === 'param' || prev === 'for') kind = 'decl';
        else if (prev === 'def') kind = 'defname';
        else if (prev === 'point' || prev === 'here') kind = 'point';
        else if (prev === 'goto') kind = 'goto';
        else if (prev === '->') kind = 'bind';
        else if (prev === '.') kind = 'field';
        else if (t[j] === '=' && j + 1 < n && !/[=\s#]/.test(t[j + 1])) kind = 'named';
        else if (t[j] === '(') kind = 'call';
        else kind = 'name';
        push(kind, i, j, { word: w });
        prev = pointWord && kind === 'command' ? w : 'value';
      }
      stmtStart = false;
      i = j;
    } else if (/[0-9]/.test(ch) || (ch === '.' && /[0-9]/.test(t[i + 1] || ''))) {
      const rest = t.slice(i, i + 200);
      const num = /^(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?(?![A-Za-z0-9_.])/.exec(rest);
      const len = num ? num[0].length : /^[0-9.][A-Za-z0-9_.]*/.exec(rest)[0].length;
      push(num ? 'number' : 'bad-number', i, i + len);
      i += len;
      stmtStart = false;
      prev = 'value';
    } else if (t.startsWith('->', i)) {
      i += 2;
      prev = '->';
      stmtStart = false;
    } else {
      if (ch === ';' || ch === '{') stmtStart = true;
      else stmtStart = false;
      if (ch === '{' || ch === ';') inFor = false;
      prev = ch;
      i++;
    }
  }
  return spans;
}

/** The scope a pestLex span's characters must have, or `null` for no check. */
function expectedScope(span, tables) {
  switch (span.kind) {
    case 'comment':
      return 'comment.line.number-sign.armscript';
    case 'string':
      return 'string.quoted.double.armscript';
    case 'number':
      return 'constant.numeric.armscript';
    case 'bad-number':
      return 'invalid.illegal.numeric.armscript';
    case 'keyword':
      return KEYWORD_SCOPES[span.word] ? KEYWORD_SCOPES[span.word][0] : 'keyword';
    case 'rhai':
      return 'source.rhai';
    case 'rhai-open':
      return 'punctuation.section.embedded.begin.armscript';
    case 'rhai-close':
      return 'punctuation.section.embedded.end.armscript';
    case 'rhai-comment':
      return 'comment';
    case 'rhai-string':
      return 'string';
    case 'command':
      return tables.commands.some((s) => s.name === span.word) || tables.pointWords.includes(span.word)
        ? 'support.function.command.armscript'
        : null;
    case 'for-word':
      return 'keyword.control.loop.armscript';
    case 'defname':
      return 'entity.name.function.definition.armscript';
    case 'point':
      return 'entity.name.variable.point.armscript';
    case 'goto':
      return 'variable.other.point.armscript';
    case 'assign':
      return 'variable.other.assignment.armscript';
    case 'decl':
    case 'bind':
      return 'entity.name.variable';
    case 'named':
      return 'variable.parameter.armscript';
    case 'field':
      return 'variable.other.property.armscript';
    case 'call':
      return tables.builtins.includes(span.word) ? 'support.function.builtin.armscript' : 'entity.name.function.call.armscript';
    case 'name':
      if (tables.sensors.includes(span.word)) return 'variable.language.sensor.armscript';
      if (span.word === 'pose') return 'variable.language.pose.armscript';
      // A positional word after its command (`vmove up`, `grip open`).
      if (tables.commands.some((s) => s.words.includes(span.word))) return null;
      return 'variable.other.armscript';
    default:
      return null;
  }
}

/** Check one tokenised .arm document against pestLex. Returns the checks made. */
function checkAgainstPest(c, name, text, doc, tables) {
  const before = c.count;
  const scopes = charScopes(doc, text.length);
  const spans = pestLex(text, tables);
  const inRhai = new Array(text.length).fill(false);
  const inText = new Array(text.length).fill(false); // comments and strings, .arm's and Rhai's
  for (const s of spans) {
    if (s.kind === 'rhai') for (let k = s.start; k < s.end; k++) inRhai[k] = true;
    if (['comment', 'string', 'rhai-comment', 'rhai-string'].includes(s.kind)) {
      for (let k = s.start; k < s.end; k++) inText[k] = true;
    }
  }
  for (const s of spans) {
    const want = expectedScope(s, tables);
    if (!want) continue;
    // Names are checked at their first character, the rest span by span.
    const last = ['comment', 'string', 'number', 'bad-number', 'rhai', 'rhai-comment', 'rhai-string'].includes(s.kind) ? s.end : s.start + 1;
    let bad = -1;
    for (let k = s.start; k < last; k++) {
      if (scopes[k] === null) continue; // a line break inside
      if (!hasScope(scopes[k], want)) {
        bad = k;
        break;
      }
    }
    c.ok(bad < 0, () => `${name}:${lineCol(text, bad)}: ${s.kind} ${JSON.stringify(text.slice(s.start, Math.min(s.end, s.start + 40)))} should be ${want} at ${JSON.stringify(text[bad])}; has ${(scopes[bad] || []).join(' ')}`);
  }
  // Every character: embedded Rhai exactly inside rhai blocks; nothing in a
  // comment or string scoped as code.
  let wrongRhai = -1;
  let codeInText = -1;
  let badKeyword = -1;
  const kwSpans = spans.filter((s) => s.kind === 'keyword' || s.kind === 'for-word');
  for (let k = 0; k < text.length; k++) {
    const s = scopes[k];
    if (s === null) continue;
    if (wrongRhai < 0 && hasScope(s, 'source.rhai') !== inRhai[k]) wrongRhai = k;
    if (codeInText < 0 && inText[k] && !hasScope(s, 'meta.interpolation') && NOT_IN_TEXT.some((x) => hasScope(s, x))) codeInText = k;
    const kwLike = ['keyword.control', 'keyword.other', 'storage.type', 'constant.language.boolean', 'keyword.operator.logical'].some((x) => hasScope(s, x));
    if (badKeyword < 0 && kwLike && !inRhai[k] && !kwSpans.some((w) => w.start <= k && k < w.end)) badKeyword = k;
  }
  const show = (k) => `${JSON.stringify(text[k])}; has ${(scopes[k] || []).join(' ')}`;
  c.ok(wrongRhai < 0, () => `${name}:${lineCol(text, wrongRhai)}: ${inRhai[wrongRhai] ? 'inside' : 'outside'} a rhai block by arm.pest, ${show(wrongRhai)}`);
  c.ok(codeInText < 0, () => `${name}:${lineCol(text, codeInText)}: in a comment or string, scoped as code: ${show(codeInText)}`);
  c.ok(badKeyword < 0, () => `${name}:${lineCol(text, badKeyword)}: scoped as a keyword, but arm.pest reads no keyword there: ${show(badKeyword)}`);
  return c.count - before;
}

/** Check a .rhai file: strings and comments where rhai_code finds them, nothing left open. */
function checkRhaiFile(c, name, text, doc) {
  const spans = [];
  rhaiCode(text, 0, spans, true);
  const scopes = charScopes(doc, text.length);
  for (const s of spans) {
    const want = s.kind === 'rhai-comment' ? 'comment' : 'string';
    let bad = -1;
    for (let k = s.start; k < s.end && bad < 0; k++) {
      if (scopes[k] === null) continue;
      if (!hasScope(scopes[k], want) || (!hasScope(scopes[k], 'meta.interpolation') && NOT_IN_TEXT.some((x) => hasScope(scopes[k], x)))) bad = k;
    }
    c.ok(bad < 0, () => `${name}:${lineCol(text, bad)}: should be only ${want}: ${JSON.stringify(text[bad])} has ${(scopes[bad] || []).join(' ')}`);
  }
  return spans.length;
}

// ---------------------------------------------------------------- the corpus

/** The ```arm blocks of docs/*.md, found as tests/docs.rs finds them. */
function docBlocks() {
  const out = [];
  const dir = path.join(REPO, 'docs');
  for (const f of fs.readdirSync(dir).filter((f) => f.endsWith('.md')).sort()) {
    let cur = null;
    for (const [i, line] of read(path.join(dir, f)).split('\n').entries()) {
      const t = line.trimStart();
      if (!cur && t.startsWith('```')) {
        const [lang, ...flags] = t.replace(/^`+/, '').split(',').map((s) => s.trim());
        cur = { name: `docs/${f}:${i + 1}`, lang, flags, code: '' };
      } else if (cur && t.startsWith('```')) {
        if (cur.lang === 'arm') out.push(cur);
        cur = null;
      } else if (cur) {
        cur.code += line + '\n';
      }
    }
  }
  return out;
}

function listArm(dir, ext = '.arm') {
  const d = path.join(REPO, dir);
  if (!fs.existsSync(d)) return [];
  return fs
    .readdirSync(d)
    .filter((f) => f.endsWith(ext))
    .sort()
    .map((f) => ({ name: `${dir}/${f}`, code: read(path.join(d, f)) }));
}

// Rhai blocks as grammar/arm.pest reads them that no shipped script has.
// (`arm check` refuses the first line today: its brace pre-check in
// src/syntax counts the braces in Rhai block comments and back-ticked
// strings, which arm.pest's rhai_code skips.)
const PEST_CASES = [
  'rhai { /* } */ let s = `}`; let t = "\\"}"; }',
  'home',
  'rhai { let m = #{ a: #{ b: 1 } }; if true { } } # after',
  'print 1; rhai { // }',
  '  let u = 2;',
  '}; home',
].join('\n');

function corpus() {
  const docs = docBlocks();
  return {
    valid: [
      ...listArm('scripts'),
      ...listArm('tests/data/ok'),
      { name: 'editors/vscode/test/fixture.arm', code: read(path.join(__dirname, 'fixture.arm')) },
      ...docs.filter((b) => !b.flags.includes('fails')),
      { name: '(Rhai blocks as arm.pest reads them)', code: PEST_CASES },
    ],
    tokenizeOnly: [...listArm('tests/data/errors'), ...docs.filter((b) => b.flags.includes('fails'))],
    rhai: [...listArm('scripts/lib', '.rhai'), { name: 'editors/vscode/test/fixture.rhai', code: read(path.join(__dirname, 'fixture.rhai')) }],
    counts: {
      scripts: listArm('scripts').length,
      ok: listArm('tests/data/ok').length,
      docs: docs.length,
      errors: listArm('tests/data/errors').length,
    },
  };
}

function checkDoc(c, grammar, item, rootDepthRequired) {
  const doc = tokenize(grammar, item.code);
  c.ok(doc.errors.length === 0, () => `${item.name}: tokenising threw: ${doc.errors.join('; ')}`);
  c.ok(doc.logged.length === 0, () => `${item.name}: vscode-textmate logged: ${doc.logged.slice(0, 3).join(' | ')}`);
  c.ok(doc.stopped.length === 0, () => `${item.name}: tokenising stopped early on lines ${doc.stopped.join(', ')}`);
  if (rootDepthRequired) c.ok(doc.depth === 1, () => `${item.name}: a region is still open at the end (rule stack depth ${doc.depth})`);
  return doc;
}

/**
 * All the checks that need only grammars; returns what it counted. The
 * documents that need only tokenise (among them an 80 000-character line)
 * can be left out: they carry no scopes to check.
 */
function runChecks(c, grammars, raw, tables, { tokenizeOnly = true } = {}) {
  const { arm, rhai } = grammars;
  const stats = { lines: 0, pest: 0 };
  checkTables(c, arm, raw, tables);
  stats.fixture = checkFixture(c, arm, path.join(__dirname, 'fixture.arm'));
  stats.fixtureRhai = checkFixture(c, rhai, path.join(__dirname, 'fixture.rhai'));
  const corp = corpus();
  for (const item of corp.valid) {
    const doc = checkDoc(c, arm, item, true);
    stats.lines += doc.lines.length;
    stats.pest += checkAgainstPest(c, item.name, item.code, doc, tables);
  }
  if (tokenizeOnly) for (const item of corp.tokenizeOnly) stats.lines += checkDoc(c, arm, item, false).lines.length;
  for (const item of corp.rhai) {
    const doc = checkDoc(c, rhai, item, true);
    stats.lines += doc.lines.length;
    stats.pest += checkRhaiFile(c, item.name, item.code, doc);
  }
  stats.corpus = corp;
  return stats;
}

// ---------------------------------------------------------------- package.json and the language configuration

function checkPackage(c) {
  const pkg = JSON.parse(read(path.join(HERE, 'package.json')));
  const langs = pkg.contributes.languages;
  const arm = langs.find((l) => l.id === 'armscript');
  c.ok(arm && arm.extensions.includes('.arm'), 'package.json: language armscript for *.arm');
  c.ok(pkg.activationEvents.includes('onLanguage:armscript'), 'package.json: activates on armscript files');
  c.ok(fs.existsSync(path.join(HERE, pkg.main)), `package.json: main ${pkg.main} exists`);
  c.ok(pkg.dependencies && pkg.dependencies['vscode-languageclient'], 'package.json: depends on vscode-languageclient');
  const setting = pkg.contributes.configuration.properties['armscript.server.path'];
  c.ok(setting && setting.default === 'arm', 'package.json: setting armscript.server.path, default `arm`');
  for (const l of langs) {
    if (!l.configuration) continue;
    const p = path.join(HERE, l.configuration);
    c.ok(fs.existsSync(p), `package.json: ${l.configuration} exists`);
    JSON.parse(read(p));
  }
  const raw = {};
  for (const g of pkg.contributes.grammars) {
    const p = path.join(HERE, g.path);
    if (!c.ok(fs.existsSync(p), `package.json: grammar ${g.path} exists`)) continue;
    const grammar = JSON.parse(read(p));
    c.ok(grammar.scopeName === g.scopeName, `package.json: ${g.path} has scope ${g.scopeName}`);
    c.ok(langs.some((l) => l.id === g.language), `package.json: grammar ${g.path} is for a contributed language`);
    raw[g.scopeName] = grammar;
    for (const scope of Object.keys(g.embeddedLanguages || {})) {
      c.ok(read(p).includes(`"contentName": "${scope} `), `package.json: ${g.path} has a region named ${scope} (embeddedLanguages)`);
    }
  }
  c.ok(raw['source.armscript'] && raw['source.rhai'], 'package.json: contributes source.armscript and source.rhai');
  return { pkg, raw };
}

function checkLanguageConfiguration(c) {
  const conf = JSON.parse(read(path.join(HERE, 'language-configuration.json')));
  c.ok(conf.comments.lineComment === '#', 'language-configuration.json: line comments are #');
  for (const [o, cl] of [['{', '}'], ['[', ']'], ['(', ')']]) {
    c.ok(conf.brackets.some(([a, b]) => a === o && b === cl), `language-configuration.json: brackets ${o}${cl}`);
    c.ok(conf.autoClosingPairs.some((p) => p.open === o && p.close === cl), `language-configuration.json: auto-closes ${o}${cl}`);
  }
  c.ok(conf.autoClosingPairs.some((p) => p.open === '"' && p.notIn.includes('string')), 'language-configuration.json: auto-closes " outside strings');
  const inc = new RegExp(conf.indentationRules.increaseIndentPattern);
  const dec = new RegExp(conf.indentationRules.decreaseIndentPattern);
  for (const l of ['if a {', 'hmove dx=5 max=20 until light -> hit else {', 'rhai {', '} else {', 'repeat 2 {   # twice', 'print "{" ; repeat 2 {']) {
    c.ok(inc.test(l), `language-configuration.json: indents after \`${l}\``);
  }
  for (const l of ['home', '# a comment {', 'print "{"', 'if a { home }', 'print "x" # {']) {
    c.ok(!inc.test(l), `language-configuration.json: does not indent after \`${l}\``);
  }
  c.ok(dec.test('  }') && dec.test('} else {') && !dec.test('home }'), 'language-configuration.json: outdents a line starting with }');
  const word = new RegExp(conf.wordPattern, 'g');
  c.ok(JSON.stringify('hmove dx=2.5e1 touch_left'.match(word)) === JSON.stringify(['hmove', 'dx', '2.5e1', 'touch_left']), 'language-configuration.json: words are names and numbers');
}

// ---------------------------------------------------------------- broken grammars must fail

const clone = (x) => JSON.parse(JSON.stringify(x));
const MUTANTS = [
  [
    'no comment rule',
    (raw) => {
      const g = raw['source.armscript'].repository.statement;
      g.patterns = g.patterns.filter((p) => p.include !== '#comment');
    },
  ],
  [
    'Rhai braces not balanced',
    (raw) => {
      const g = raw['source.rhai'];
      g.patterns = g.patterns.filter((p) => p.include !== '#block' && p.include !== '#map');
    },
  ],
  [
    'numbers without exponents',
    (raw) => {
      const r = raw['source.armscript'].repository.number;
      r.match = r.match.replace('(?:[eE][+-]?[0-9]+)?', '');
    },
  ],
  [
    'a command missing',
    (raw) => {
      const r = raw['source.armscript'].repository.command;
      r.match = r.match.replace('|sweep', '');
    },
  ],
  [
    'strings without escapes',
    (raw) => {
      raw['source.armscript'].repository.string.patterns = [];
    },
  ],
];

// ---------------------------------------------------------------- main

async function load(onigLib, raw) {
  const reg = registry(onigLib, raw);
  return { arm: await reg.loadGrammar('source.armscript'), rhai: await reg.loadGrammar('source.rhai') };
}

async function main() {
  const t0 = process.hrtime.bigint();
  const c = new Checks();
  const say = (s) => process.stdout.write(s + '\n');
  say('armscript TextMate grammar tests (editors/vscode/test/grammar.test.js)');

  let n = c.count;
  const { raw } = checkPackage(c);
  checkLanguageConfiguration(c);
  say(`  package.json, language-configuration.json: ${c.count - n} checks`);

  const tables = languageTables();
  const onigLib = await loadOnig();
  const grammars = await load(onigLib, raw);

  n = c.count;
  const stats = runChecks(c, grammars, raw, tables);
  const params = tables.commands.reduce((a, s) => a + s.params.length, 0);
  const words = tables.commands.reduce((a, s) => a + s.words.length, 0);
  say(
    `  language tables (${tables.files.join(', ')}, grammar/arm.pest): ${tables.commands.length} commands, ` +
      `${params} parameters, ${words} positional words, ${tables.sensors.length} sensors, ` +
      `${tables.keywords.length} keywords, ${tables.builtins.length} built-in functions`,
  );
  say(`  fixtures: ${stats.fixture.asserts} assertions in test/fixture.arm, ${stats.fixtureRhai.asserts} in test/fixture.rhai`);
  const k = stats.corpus.counts;
  say(
    `  corpus: ${k.scripts} scripts/*.arm, ${k.ok} tests/data/ok, ${k.docs} docs blocks, ${k.errors} tests/data/errors, ` +
      `${stats.corpus.rhai.length} .rhai files: ${stats.lines} lines tokenised, ${stats.pest} checks against arm.pest's reading`,
  );
  say(`  ${c.count - n} checks with the shipped grammars`);

  // The same checks over broken grammars: each must fail somewhere.
  const caught = [];
  for (const [what, breakIt] of MUTANTS) {
    const broken = clone(raw);
    breakIt(broken);
    const m = new Checks();
    runChecks(m, await load(onigLib, broken), broken, tables, { tokenizeOnly: false });
    c.ok(m.failures.length > 0, `a broken grammar (${what}) passed every check: the checks are too weak`);
    caught.push(`${what}: ${m.failures.length}`);
  }
  say(`  broken grammars caught (failed checks): ${caught.join('; ')}`);

  const ms = Number(process.hrtime.bigint() - t0) / 1e6;
  const failed = c.failures;
  if (failed.length > 0) {
    say(`FAILED: ${failed.length} of ${c.count} checks (${ms.toFixed(0)} ms)`);
    for (const f of failed.slice(0, 60)) say('  - ' + f);
    if (failed.length > 60) say(`  … and ${failed.length - 60} more`);
    process.exit(1);
  }
  say(`ok: ${c.count} checks in ${ms.toFixed(0)} ms`);
}

main().catch((e) => {
  console.error(e && e.stack ? e.stack : e);
  process.exit(1);
});
