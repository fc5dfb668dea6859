//! Control laws written as expressions: a command, named sub-expressions
//! (`defs`), parameters and states with rate expressions, compiled once into
//! a flat program and evaluated in the core.
//!
//! A law reads the measured signals by the names of [`MEASURED`] (and `t`,
//! `theta_d`), its `params` (constants, folded into the program), its
//! `defs` (in any order; cycles are refused) and its `states`. The grammar:
//!
//! ```text
//! expr  := term (("+" | "-") term)*
//! term  := unary (("*" | "/") unary)*
//! unary := ("-" | "+") unary | power
//! power := atom ("^" unary)?                  (right-associative; -x^2 = -(x^2))
//! atom  := number | name | name "(" expr ("," expr)* ")" | "(" expr ")"
//! ```
//!
//! Functions: abs, sign, min, max, sqrt, exp, log, tanh, sin, cos,
//! sat(x) = clip(x, -1, 1), clip(x, lo, hi); the constant `pi`.
//!
//! The compiler is our own, about 1000 lines: it folds the parameters, shares
//! common sub-expressions, refuses unknown names, syntax errors and a
//! division by a constant 0 with the column of the error, and differentiates
//! each rate by its own state symbolically, so the states advance by the
//! exact leakage step where a rate is affine in its state (see
//! [`super::law`]). Evaluating a program is one pass over a flat list of
//! operations on a value array, with no allocation.

use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::law::{Law, LawController};
use super::{Controller, ControllerKind, Measurement, RunContext, Signals, MEASURED};
use crate::cache::Recent;
use crate::error::{FmError, FmResult};
use crate::params;
use crate::schema::{join, Checked, Rule};

/// One state of an expression law: its rate and its value at the start.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateSpec {
    /// dx/dt as an expression.
    pub rate: String,
    /// x(0).
    pub initial: f64,
}

impl<'de> Deserialize<'de> for StateSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        /// A table `{rate, initial}` (initial 0 when absent) or a pair
        /// `[rate, initial]`.
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Table {
                rate: String,
                #[serde(default)]
                initial: f64,
            },
            Pair(String, f64),
        }
        match Form::deserialize(d) {
            Ok(Form::Table { rate, initial }) | Ok(Form::Pair(rate, initial)) => {
                Ok(StateSpec { rate, initial })
            }
            Err(_) => Err(serde::de::Error::custom(
                "a state is a table {rate = \"...\", initial = 0.0} or a pair [rate, initial]",
            )),
        }
    }
}

impl Checked for BTreeMap<String, f64> {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        self.iter()
            .try_for_each(|(k, v)| rule.check(&join(name, k), *v))
    }
}

impl Checked for BTreeMap<String, String> {
    fn check(&self, _: &str, _: &Rule) -> FmResult<()> {
        Ok(())
    }
}

impl Checked for BTreeMap<String, StateSpec> {
    fn check(&self, name: &str, _: &Rule) -> FmResult<()> {
        self.iter()
            .try_for_each(|(k, s)| Rule::Finite.check(&join(&join(name, k), "initial"), s.initial))
    }
}

params! {
    /// A control law written as expressions over the measured signals, its
    /// params, defs and states: u_d = command, dx/dt = rate for each state.
    /// Compiled once in the core and closed like the built-in laws.
    pub struct ExpressionParams {
        /// The command u_d [N m], an expression.
        pub command: String = "0".to_string(), Rule::Any;
        /// Named constants the expressions read.
        pub params: BTreeMap<String, f64> = BTreeMap::new(), Rule::Finite;
        /// Named sub-expressions (a def named u_a is recorded as u_a).
        pub defs: BTreeMap<String, String> = BTreeMap::new(), Rule::Any;
        /// The law's states: name -> {rate, initial}, each recorded under its
        /// name.
        pub states: BTreeMap<String, StateSpec> = BTreeMap::new(), Rule::Any;
    }
    check(p, path) {
        Program::compile(p).map(|_| ()).map_err(|e| e.at(&p.source(), path))
    }
}

impl ControllerKind for ExpressionParams {
    fn build(&self) -> Box<dyn Controller> {
        match Program::compile(self) {
            Ok(law) => Box::new(LawController::new(law)),
            // Unreachable after validation, which compiles the law; a
            // command that is NaN stops the run as diverged.
            Err(_) => Box::new(LawController::new(Program::nan(1))),
        }
    }

    /// With sensors, every signal the law reads is one they give: the
    /// compiled law's reads, each reported at the first expression naming
    /// it.
    fn check_run(&self, run: &RunContext, path: &str) -> FmResult<()> {
        let Some(sensed) = run.sensed else {
            return Ok(());
        };
        let reads = Program::compile(self)
            .map_err(|e| e.at(&self.source(), path))?
            .reads();
        let Some(i) =
            (0..MEASURED.len()).find(|&i| reads.contains(i) && !sensed.contains(&MEASURED[i].name))
        else {
            return Ok(());
        };
        let name = MEASURED[i].name;
        let at = self.source().first_reading(name);
        run.check_sensed(&join(path, &at), name)
    }
}

/// Where an expression of a law failed to compile.
#[derive(Debug, Clone, PartialEq)]
pub struct ExprError {
    /// Which expression: "command", "defs.NAME", "states.NAME.rate", or a
    /// name ("params.NAME", "states.NAME") that clashes.
    pub field: String,
    /// 0-based character position in that expression.
    pub pos: usize,
    pub message: String,
}

impl ExprError {
    /// The error as a named parameter error at `path` of the law `src`.
    pub(crate) fn at(self, src: &Source<'_>, path: &str) -> FmError {
        let text = src.text(&self.field);
        let value = match &text {
            Some(t) => excerpt(t, self.pos),
            None => "(name)".to_string(),
        };
        let reason = match text {
            Some(_) => format!("column {}: {}", self.pos + 1, self.message),
            None => self.message,
        };
        FmError::invalid(join(path, &self.field), value, reason)
    }
}

/// A law's expressions, whatever runs it: its commands by field name
/// (`command` for one joint or link; `command_1`, `command_2` across the
/// arm's joints), its params, defs and states.
pub(crate) struct Source<'a> {
    pub commands: Vec<(&'static str, &'a str)>,
    /// Whether a def named `u_a` is recorded (the single link's law).
    pub records_u_a: bool,
    pub params: &'a BTreeMap<String, f64>,
    pub defs: &'a BTreeMap<String, String>,
    pub states: &'a BTreeMap<String, StateSpec>,
}

impl Source<'_> {
    /// Every expression with its field: the commands, the defs, the rates.
    fn parts(&self) -> impl Iterator<Item = (String, &str)> + '_ {
        let commands = self.commands.iter().map(|(f, e)| (f.to_string(), *e));
        let defs = self
            .defs
            .iter()
            .map(|(n, e)| (format!("defs.{n}"), e.as_str()));
        let rates = self
            .states
            .iter()
            .map(|(n, s)| (format!("states.{n}.rate"), s.rate.as_str()));
        commands.chain(defs).chain(rates)
    }

    /// The text of the expression `field` ("command", "defs.NAME",
    /// "states.NAME.rate"), None for a name's own field.
    fn text(&self, field: &str) -> Option<String> {
        self.parts()
            .find(|(f, _)| f == field)
            .map(|(_, e)| e.to_string())
    }

    /// The field of the first expression that names `name` (the first
    /// command when none does).
    pub(crate) fn first_reading(&self, name: &str) -> String {
        self.parts()
            .find(|(_, e)| names(e).iter().any(|w| w == name))
            .map(|(f, _)| f)
            .unwrap_or_else(|| self.commands[0].0.to_string())
    }
}

impl ExpressionParams {
    /// The law's expressions.
    pub(crate) fn source(&self) -> Source<'_> {
        Source {
            commands: vec![("command", &self.command)],
            records_u_a: true,
            params: &self.params,
            defs: &self.defs,
            states: &self.states,
        }
    }
}

/// Characters of an expression an error quotes around its column.
const EXCERPT_CHARS: usize = 60;

/// The expression `text` quoted (escaped, so that control characters do not
/// reach the terminal raw), or, when longer than [`EXCERPT_CHARS`], the part
/// around the character `pos` with the length of the whole.
fn excerpt(text: &str, pos: usize) -> String {
    let n = text.chars().count();
    if n <= EXCERPT_CHARS {
        return format!("{text:?}");
    }
    let start = pos.saturating_sub(EXCERPT_CHARS / 2).min(n - EXCERPT_CHARS);
    let part: String = text.chars().skip(start).take(EXCERPT_CHARS).collect();
    let before = if start > 0 { "..." } else { "" };
    let after = if start + EXCERPT_CHARS < n { "..." } else { "" };
    format!("{before}{part:?}{after} ({n} characters)")
}

// ------------------------------------------------------------------ lexing

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    Op(char),
    End,
}

/// The names an expression reads (empty for one that does not lex; the
/// law's validation reports that).
pub fn names(src: &str) -> Vec<String> {
    lex(src)
        .map(|toks| {
            toks.into_iter()
                .filter_map(|(t, _)| match t {
                    Tok::Name(n) => Some(n),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default()
}

fn lex(src: &str) -> Result<Vec<(Tok, usize)>, (usize, String)> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            match text.parse::<f64>() {
                Ok(x) => out.push((Tok::Num(x), start)),
                Err(_) => return Err((start, format!("`{text}` is not a number"))),
            }
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Tok::Name(chars[start..i].iter().collect()), start));
        } else if "+-*/^(),".contains(c) {
            out.push((Tok::Op(c), i));
            i += 1;
        } else {
            return Err((i, format!("unexpected character `{}`", c.escape_debug())));
        }
    }
    out.push((Tok::End, chars.len()));
    Ok(out)
}

// ------------------------------------------------------------------ parsing

#[derive(Debug, Clone)]
enum Ast {
    Num(f64, usize),
    Name(String, usize),
    Neg(Box<Ast>),
    Bin(char, Box<Ast>, Box<Ast>, usize),
    Call(String, Vec<Ast>, usize),
}

/// How deep an expression law may nest, with its definitions substituted:
/// each operator of a chain (`a + b + c` is two), each unary sign, each
/// call and each pair of parentheses is a level. The parser and the
/// compiler recurse once per level, so this bounds their stack (well within
/// a sweep worker thread's); a deeper law is refused, naming this limit.
pub const MAX_DEPTH: usize = 400;

/// The message of a law past [`MAX_DEPTH`].
fn too_deep() -> String {
    format!(
        "nests deeper than {MAX_DEPTH} levels (each operator of a chain, sign, call, \
         parenthesis and definition used counts one): split it into definitions of \
         less depth or write it as a linear law"
    )
}

struct Parser {
    toks: Vec<(Tok, usize)>,
    at: usize,
    /// Recursion depth of `unary`, through which every nesting passes.
    nesting: usize,
}

/// A parsed subtree and its depth (levels of [`MAX_DEPTH`]).
type Parsed = (Ast, usize);

type PResult<T> = Result<T, (usize, String)>;

impl Parser {
    fn peek(&self) -> &Tok {
        &self.toks[self.at.min(self.toks.len() - 1)].0
    }

    fn pos(&self) -> usize {
        self.toks[self.at.min(self.toks.len() - 1)].1
    }

    fn eat(&mut self, c: char) -> bool {
        if *self.peek() == Tok::Op(c) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, c: char) -> PResult<()> {
        if self.eat(c) {
            Ok(())
        } else {
            Err((
                self.pos(),
                format!("expected `{c}`, found {}", self.found()),
            ))
        }
    }

    fn found(&self) -> String {
        match self.peek() {
            Tok::Num(x) => format!("the number {x}"),
            Tok::Name(n) => format!("`{n}`"),
            Tok::Op(c) => format!("`{c}`"),
            Tok::End => "the end".to_string(),
        }
    }

    /// `depth`, or the error of a law past [`MAX_DEPTH`] at `pos`.
    fn level(depth: usize, pos: usize) -> PResult<usize> {
        if depth > MAX_DEPTH {
            Err((pos, too_deep()))
        } else {
            Ok(depth)
        }
    }

    fn expr(&mut self) -> PResult<Parsed> {
        let (mut a, mut d) = self.term()?;
        loop {
            let pos = self.pos();
            let op = match self.peek() {
                Tok::Op(c @ ('+' | '-')) => *c,
                _ => return Ok((a, d)),
            };
            self.at += 1;
            let (b, db) = self.term()?;
            d = Self::level(d.max(db) + 1, pos)?;
            a = Ast::Bin(op, Box::new(a), Box::new(b), pos);
        }
    }

    fn term(&mut self) -> PResult<Parsed> {
        let (mut a, mut d) = self.unary()?;
        loop {
            let pos = self.pos();
            let op = match self.peek() {
                Tok::Op(c @ ('*' | '/')) => *c,
                _ => return Ok((a, d)),
            };
            self.at += 1;
            let (b, db) = self.unary()?;
            d = Self::level(d.max(db) + 1, pos)?;
            a = Ast::Bin(op, Box::new(a), Box::new(b), pos);
        }
    }

    fn unary(&mut self) -> PResult<Parsed> {
        let pos = self.pos();
        // The levels around this one (a leaf inside MAX_DEPTH calls is fine).
        Self::level(self.nesting, pos)?;
        self.nesting += 1;
        let r = self.unary_inner(pos);
        self.nesting -= 1;
        r
    }

    fn unary_inner(&mut self, pos: usize) -> PResult<Parsed> {
        if self.eat('-') {
            let (x, d) = self.unary()?;
            return Ok((Ast::Neg(Box::new(x)), Self::level(d + 1, pos)?));
        }
        if self.eat('+') {
            return self.unary();
        }
        let (base, db) = self.atom()?;
        let pos = self.pos();
        if self.eat('^') {
            let (e, de) = self.unary()?;
            let d = Self::level(db.max(de) + 1, pos)?;
            return Ok((Ast::Bin('^', Box::new(base), Box::new(e), pos), d));
        }
        Ok((base, db))
    }

    fn atom(&mut self) -> PResult<Parsed> {
        let pos = self.pos();
        match self.peek().clone() {
            Tok::Num(x) => {
                self.at += 1;
                Ok((Ast::Num(x, pos), 0))
            }
            Tok::Name(n) => {
                self.at += 1;
                if self.eat('(') {
                    let (first, mut d) = self.expr()?;
                    let mut args = vec![first];
                    while self.eat(',') {
                        let (a, da) = self.expr()?;
                        d = d.max(da);
                        args.push(a);
                    }
                    self.expect(')')?;
                    Ok((Ast::Call(n, args, pos), Self::level(d + 1, pos)?))
                } else {
                    Ok((Ast::Name(n, pos), 0))
                }
            }
            Tok::Op('(') => {
                self.at += 1;
                let e = self.expr()?;
                self.expect(')')?;
                Ok(e)
            }
            _ => Err((
                pos,
                format!("expected a number, a name or `(`, found {}", self.found()),
            )),
        }
    }
}

fn parse(src: &str) -> PResult<Ast> {
    let mut p = Parser {
        toks: lex(src)?,
        at: 0,
        nesting: 0,
    };
    let (e, _) = p.expr()?;
    if *p.peek() != Tok::End {
        return Err((
            p.pos(),
            format!("expected an operator, found {}", p.found()),
        ));
    }
    Ok(e)
}

// ----------------------------------------------------------- the program

/// An operation of the program; operands are node indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Op {
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Pow(u32, u32),
    Powi(u32, i32),
    Neg(u32),
    Abs(u32),
    Sign(u32),
    Min(u32, u32),
    Max(u32, u32),
    Sqrt(u32),
    Exp(u32),
    Log(u32),
    Tanh(u32),
    Sin(u32),
    Cos(u32),
    Clip(u32, u32, u32),
    /// 1 where lo < x < hi, else 0 (the slope of clip).
    Inside(u32, u32, u32),
    /// 1 where a <= b, else 0 (the slope of min and max).
    Le(u32, u32),
}

impl Op {
    #[inline(always)]
    fn apply(self, v: &[f64]) -> f64 {
        self.apply_with(|i| v[i as usize])
    }

    /// The operation on the operand values `g` gives.
    #[inline(always)]
    fn apply_with(self, g: impl Fn(u32) -> f64) -> f64 {
        match self {
            Op::Add(a, b) => g(a) + g(b),
            Op::Sub(a, b) => g(a) - g(b),
            Op::Mul(a, b) => g(a) * g(b),
            Op::Div(a, b) => g(a) / g(b),
            Op::Pow(a, b) => g(a).powf(g(b)),
            Op::Powi(a, n) => g(a).powi(n),
            Op::Neg(a) => -g(a),
            Op::Abs(a) => g(a).abs(),
            Op::Sign(a) => {
                let x = g(a);
                if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else {
                    x
                }
            }
            Op::Min(a, b) => g(a).min(g(b)),
            Op::Max(a, b) => g(a).max(g(b)),
            Op::Sqrt(a) => g(a).sqrt(),
            Op::Exp(a) => g(a).exp(),
            Op::Log(a) => g(a).ln(),
            Op::Tanh(a) => g(a).tanh(),
            Op::Sin(a) => g(a).sin(),
            Op::Cos(a) => g(a).cos(),
            Op::Clip(x, lo, hi) => g(x).max(g(lo)).min(g(hi)),
            Op::Inside(x, lo, hi) => f64::from(u8::from(g(x) > g(lo) && g(x) < g(hi))),
            Op::Le(a, b) => f64::from(u8::from(g(a) <= g(b))),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Node {
    Input,
    Const(f64),
    Op(Op),
}

/// The graph of a law: inputs (the measurement, then the states), folded
/// constants and shared operations, in an order where operands come first.
struct Graph {
    nodes: Vec<Node>,
    consts: HashMap<u64, u32>,
    ops: HashMap<Op, u32>,
}

impl Graph {
    fn new(inputs: usize) -> Self {
        Graph {
            nodes: vec![Node::Input; inputs],
            consts: HashMap::new(),
            ops: HashMap::new(),
        }
    }

    fn constant(&mut self, x: f64) -> u32 {
        if let Some(&i) = self.consts.get(&x.to_bits()) {
            return i;
        }
        let i = self.nodes.len() as u32;
        self.nodes.push(Node::Const(x));
        self.consts.insert(x.to_bits(), i);
        i
    }

    fn value(&self, i: u32) -> Option<f64> {
        match self.nodes[i as usize] {
            Node::Const(x) => Some(x),
            _ => None,
        }
    }

    /// The node of `op`: folded when its operands are constants, simplified
    /// for the neutral elements, shared when it exists.
    fn op(&mut self, op: Op) -> u32 {
        let c = |g: &Self, i: u32| g.value(i);
        let operands: &[u32] = match &op {
            Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b)
            | Op::Div(a, b)
            | Op::Pow(a, b)
            | Op::Min(a, b)
            | Op::Max(a, b)
            | Op::Le(a, b) => &[*a, *b],
            Op::Clip(a, b, d) | Op::Inside(a, b, d) => &[*a, *b, *d],
            Op::Powi(a, _)
            | Op::Neg(a)
            | Op::Abs(a)
            | Op::Sign(a)
            | Op::Sqrt(a)
            | Op::Exp(a)
            | Op::Log(a)
            | Op::Tanh(a)
            | Op::Sin(a)
            | Op::Cos(a) => std::slice::from_ref(a),
        };
        if operands.iter().all(|&i| c(self, i).is_some()) {
            let x = op.apply_with(|i| c(self, i).unwrap_or(f64::NAN));
            return self.constant(x);
        }
        let is = |g: &Self, i: u32, x: f64| c(g, i) == Some(x);
        match op {
            Op::Add(a, b) if is(self, a, 0.0) => return b,
            Op::Add(a, b) | Op::Sub(a, b) if is(self, b, 0.0) => return a,
            Op::Sub(a, b) if is(self, a, 0.0) => return self.op(Op::Neg(b)),
            Op::Mul(a, b) if is(self, a, 1.0) => return b,
            Op::Mul(a, b) | Op::Div(a, b) if is(self, b, 1.0) => return a,
            // x * 0 is 0 only for finite x; the slopes, where these arise,
            // are of finite signals.
            Op::Mul(a, b) if is(self, a, 0.0) || is(self, b, 0.0) => return self.constant(0.0),
            Op::Div(a, _) if is(self, a, 0.0) => return self.constant(0.0),
            Op::Pow(a, b) => {
                if let Some(e) = c(self, b) {
                    if e == e.trunc() && e.abs() <= 64.0 {
                        return self.op(Op::Powi(a, e as i32));
                    }
                }
            }
            Op::Powi(a, 1) => return a,
            Op::Powi(_, 0) => return self.constant(1.0),
            _ => {}
        }
        if let Some(&i) = self.ops.get(&op) {
            return i;
        }
        let i = self.nodes.len() as u32;
        self.nodes.push(Node::Op(op));
        self.ops.insert(op, i);
        i
    }

    /// d node / d input `x`, memoised in `memo`.
    fn slope(&mut self, i: u32, x: u32, memo: &mut HashMap<u32, u32>) -> u32 {
        if let Some(&d) = memo.get(&i) {
            return d;
        }
        let d = match self.nodes[i as usize] {
            Node::Input => self.constant(if i == x { 1.0 } else { 0.0 }),
            Node::Const(_) => self.constant(0.0),
            Node::Op(op) => {
                let mut s = |g: &mut Self, j: u32| g.slope(j, x, memo);
                match op {
                    Op::Add(a, b) => {
                        let (da, db) = (s(self, a), s(self, b));
                        self.op(Op::Add(da, db))
                    }
                    Op::Sub(a, b) => {
                        let (da, db) = (s(self, a), s(self, b));
                        self.op(Op::Sub(da, db))
                    }
                    Op::Mul(a, b) => {
                        let (da, db) = (s(self, a), s(self, b));
                        let l = self.op(Op::Mul(da, b));
                        let r = self.op(Op::Mul(a, db));
                        self.op(Op::Add(l, r))
                    }
                    Op::Div(a, b) => {
                        // (a' - (a / b) b') / b
                        let (da, db) = (s(self, a), s(self, b));
                        let q = self.op(Op::Mul(i, db));
                        let n = self.op(Op::Sub(da, q));
                        self.op(Op::Div(n, b))
                    }
                    Op::Pow(a, b) => {
                        // a^b (b' ln a + b a' / a)
                        let (da, db) = (s(self, a), s(self, b));
                        let ln = self.op(Op::Log(a));
                        let t1 = self.op(Op::Mul(db, ln));
                        let ba = self.op(Op::Div(b, a));
                        let t2 = self.op(Op::Mul(ba, da));
                        let sum = self.op(Op::Add(t1, t2));
                        self.op(Op::Mul(i, sum))
                    }
                    Op::Powi(a, n) => {
                        let da = s(self, a);
                        let p = self.op(Op::Powi(a, n - 1));
                        let k = self.constant(f64::from(n));
                        let kp = self.op(Op::Mul(k, p));
                        self.op(Op::Mul(kp, da))
                    }
                    Op::Neg(a) => {
                        let da = s(self, a);
                        self.op(Op::Neg(da))
                    }
                    Op::Abs(a) => {
                        let da = s(self, a);
                        let sg = self.op(Op::Sign(a));
                        self.op(Op::Mul(sg, da))
                    }
                    Op::Sign(_) => self.constant(0.0),
                    Op::Min(a, b) | Op::Max(a, b) => {
                        // min picks a where a <= b, max where b <= a.
                        let (da, db) = (s(self, a), s(self, b));
                        let w = match op {
                            Op::Min(..) => self.op(Op::Le(a, b)),
                            _ => self.op(Op::Le(b, a)),
                        };
                        let diff = self.op(Op::Sub(da, db));
                        let wd = self.op(Op::Mul(w, diff));
                        self.op(Op::Add(db, wd))
                    }
                    Op::Sqrt(a) => {
                        let da = s(self, a);
                        let two = self.constant(2.0);
                        let den = self.op(Op::Mul(two, i));
                        self.op(Op::Div(da, den))
                    }
                    Op::Exp(a) => {
                        let da = s(self, a);
                        self.op(Op::Mul(i, da))
                    }
                    Op::Log(a) => {
                        let da = s(self, a);
                        self.op(Op::Div(da, a))
                    }
                    Op::Tanh(a) => {
                        let da = s(self, a);
                        let sq = self.op(Op::Powi(i, 2));
                        let one = self.constant(1.0);
                        let k = self.op(Op::Sub(one, sq));
                        self.op(Op::Mul(k, da))
                    }
                    Op::Sin(a) => {
                        let da = s(self, a);
                        let c = self.op(Op::Cos(a));
                        self.op(Op::Mul(c, da))
                    }
                    Op::Cos(a) => {
                        let da = s(self, a);
                        let sn = self.op(Op::Sin(a));
                        let m = self.op(Op::Mul(sn, da));
                        self.op(Op::Neg(m))
                    }
                    Op::Clip(v, lo, hi) => {
                        // v' inside (lo, hi), else the slope of the bound it sits on.
                        let (dv, dlo, dhi) = (s(self, v), s(self, lo), s(self, hi));
                        let inside = self.op(Op::Inside(v, lo, hi));
                        let below = self.op(Op::Le(v, lo));
                        let one = self.constant(1.0);
                        let rest = self.op(Op::Sub(one, inside));
                        let above = self.op(Op::Sub(rest, below));
                        let t1 = self.op(Op::Mul(inside, dv));
                        let t2 = self.op(Op::Mul(below, dlo));
                        let t3 = self.op(Op::Mul(above, dhi));
                        let t12 = self.op(Op::Add(t1, t2));
                        self.op(Op::Add(t12, t3))
                    }
                    Op::Inside(..) | Op::Le(..) => self.constant(0.0),
                }
            }
        };
        memo.insert(i, d);
        d
    }

    /// The operations `outputs` need, in evaluation order.
    fn schedule(&self, outputs: &[u32]) -> Vec<(u32, Op)> {
        let need = self.needed(outputs);
        (0..self.nodes.len())
            .filter(|&i| need[i])
            .filter_map(|i| match self.nodes[i] {
                Node::Op(op) => Some((i as u32, op)),
                _ => None,
            })
            .collect()
    }

    /// Which nodes `outputs` depend on (themselves included).
    fn needed(&self, outputs: &[u32]) -> Vec<bool> {
        let mut need = vec![false; self.nodes.len()];
        let mut stack: Vec<u32> = outputs.to_vec();
        while let Some(i) = stack.pop() {
            if std::mem::replace(&mut need[i as usize], true) {
                continue;
            }
            if let Node::Op(op) = self.nodes[i as usize] {
                let mut push = |j: u32| stack.push(j);
                match op {
                    Op::Add(a, b)
                    | Op::Sub(a, b)
                    | Op::Mul(a, b)
                    | Op::Div(a, b)
                    | Op::Pow(a, b)
                    | Op::Min(a, b)
                    | Op::Max(a, b)
                    | Op::Le(a, b) => {
                        push(a);
                        push(b);
                    }
                    Op::Clip(a, b, d) | Op::Inside(a, b, d) => {
                        push(a);
                        push(b);
                        push(d);
                    }
                    Op::Powi(a, _)
                    | Op::Neg(a)
                    | Op::Abs(a)
                    | Op::Sign(a)
                    | Op::Sqrt(a)
                    | Op::Exp(a)
                    | Op::Log(a)
                    | Op::Tanh(a)
                    | Op::Sin(a)
                    | Op::Cos(a) => push(a),
                }
            }
        }
        need
    }
}

/// What a name in an expression stands for while compiling.
enum Meaning {
    Node(u32),
    Def(String),
}

struct Compiler<'a> {
    graph: Graph,
    names: HashMap<String, Meaning>,
    defs: &'a BTreeMap<String, String>,
    /// Defs compiled (their node) and being compiled (None).
    done: HashMap<String, Option<u32>>,
    /// Recursion depth of `ast` through the definitions being substituted:
    /// the depth of the law with them written out.
    nesting: usize,
}

impl Compiler<'_> {
    fn known(&self) -> String {
        let mut k: Vec<&str> = self.names.keys().map(String::as_str).collect();
        k.sort_unstable();
        k.join(", ")
    }

    fn name(&mut self, n: &str, pos: usize, field: &str) -> Result<u32, ExprError> {
        let err = |message: String| ExprError {
            field: field.to_string(),
            pos,
            message,
        };
        match self.names.get(n) {
            Some(Meaning::Node(i)) => Ok(*i),
            Some(Meaning::Def(d)) => {
                let d = d.clone();
                match self.done.get(&d) {
                    Some(Some(i)) => Ok(*i),
                    Some(None) => Err(err(format!("`{n}` is defined in terms of itself"))),
                    None => {
                        self.done.insert(d.clone(), None);
                        let i = self.source(&self.defs[&d].clone(), &format!("defs.{d}"))?;
                        self.done.insert(d, Some(i));
                        Ok(i)
                    }
                }
            }
            None if n == "pi" => Ok(self.graph.constant(std::f64::consts::PI)),
            None => Err(err(format!(
                "unknown name `{n}` (known: pi, {})",
                self.known()
            ))),
        }
    }

    fn source(&mut self, src: &str, field: &str) -> Result<u32, ExprError> {
        let ast = parse(src).map_err(|(pos, message)| ExprError {
            field: field.to_string(),
            pos,
            message,
        })?;
        self.ast(&ast, field)
    }

    fn ast(&mut self, a: &Ast, field: &str) -> Result<u32, ExprError> {
        // A leaf is at level 0, so a law of depth MAX_DEPTH recurses once
        // more, into its deepest leaf.
        if self.nesting > MAX_DEPTH {
            let pos = match a {
                Ast::Num(_, p) | Ast::Name(_, p) | Ast::Bin(_, _, _, p) | Ast::Call(_, _, p) => *p,
                Ast::Neg(_) => 0,
            };
            return Err(ExprError {
                field: field.to_string(),
                pos,
                message: too_deep(),
            });
        }
        self.nesting += 1;
        let r = self.ast_inner(a, field);
        self.nesting -= 1;
        let i = r?;
        // A constant that overflows (1e999, 10^400) or is undefined
        // (0 * 1e999) would fail every run: refused here, where it is written.
        match self.graph.value(i) {
            Some(x) if !x.is_finite() => {
                let pos = match a {
                    Ast::Num(_, p)
                    | Ast::Name(_, p)
                    | Ast::Bin(_, _, _, p)
                    | Ast::Call(_, _, p) => *p,
                    Ast::Neg(_) => 0,
                };
                Err(ExprError {
                    field: field.to_string(),
                    pos,
                    message: format!("a constant that is {x}: every constant must be finite"),
                })
            }
            _ => Ok(i),
        }
    }

    fn ast_inner(&mut self, a: &Ast, field: &str) -> Result<u32, ExprError> {
        let err = |pos: usize, message: String| ExprError {
            field: field.to_string(),
            pos,
            message,
        };
        Ok(match a {
            Ast::Num(x, _) => self.graph.constant(*x),
            Ast::Name(n, pos) => self.name(n, *pos, field)?,
            Ast::Neg(x) => {
                let x = self.ast(x, field)?;
                self.graph.op(Op::Neg(x))
            }
            Ast::Bin(op, x, y, pos) => {
                let (x, y) = (self.ast(x, field)?, self.ast(y, field)?);
                if *op == '/' && self.graph.value(y) == Some(0.0) {
                    return Err(err(*pos, "division by a constant that is 0".to_string()));
                }
                self.graph.op(match op {
                    '+' => Op::Add(x, y),
                    '-' => Op::Sub(x, y),
                    '*' => Op::Mul(x, y),
                    '/' => Op::Div(x, y),
                    _ => Op::Pow(x, y),
                })
            }
            Ast::Call(f, args, pos) => {
                let want = match f.as_str() {
                    "min" | "max" => 2,
                    "clip" => 3,
                    "abs" | "sign" | "sqrt" | "exp" | "log" | "tanh" | "sin" | "cos" | "sat" => 1,
                    _ => {
                        return Err(err(
                            *pos,
                            format!(
                                "unknown function `{f}` (known: abs, sign, min, max, sqrt, \
                                 exp, log, tanh, sin, cos, sat, clip)"
                            ),
                        ))
                    }
                };
                if args.len() != want {
                    return Err(err(
                        *pos,
                        format!("`{f}` takes {want} argument(s), given {}", args.len()),
                    ));
                }
                let mut v = Vec::with_capacity(3);
                for x in args {
                    v.push(self.ast(x, field)?);
                }
                if f == "clip" {
                    if let (Some(lo), Some(hi)) = (self.graph.value(v[1]), self.graph.value(v[2])) {
                        if lo > hi {
                            return Err(err(
                                *pos,
                                format!("clip's lower bound {lo} is above its upper bound {hi}"),
                            ));
                        }
                    }
                }
                let g = &mut self.graph;
                match f.as_str() {
                    "min" => g.op(Op::Min(v[0], v[1])),
                    "max" => g.op(Op::Max(v[0], v[1])),
                    "clip" => g.op(Op::Clip(v[0], v[1], v[2])),
                    "abs" => g.op(Op::Abs(v[0])),
                    "sign" => g.op(Op::Sign(v[0])),
                    "sqrt" => g.op(Op::Sqrt(v[0])),
                    "exp" => g.op(Op::Exp(v[0])),
                    "log" => g.op(Op::Log(v[0])),
                    "tanh" => g.op(Op::Tanh(v[0])),
                    "sin" => g.op(Op::Sin(v[0])),
                    "cos" => g.op(Op::Cos(v[0])),
                    _ => {
                        let (lo, hi) = (g.constant(-1.0), g.constant(1.0));
                        g.op(Op::Clip(v[0], lo, hi))
                    }
                }
            }
        })
    }
}

/// A compiled expression law: its code, shared by every copy of the law,
/// and its own node values.
pub struct Program {
    code: Arc<Code>,
    /// The node values: inputs (the input table's, then the states),
    /// constants, operations.
    values: RefCell<Vec<f64>>,
}

/// What compiling a law gives: the schedules of its outputs and the node
/// values it starts from.
struct Code {
    /// How many values the input table has (before the states).
    n_inputs: usize,
    state_names: Vec<String>,
    initial: Vec<f64>,
    values: Vec<f64>,
    /// The commands, in one schedule, and each command's node.
    commands: (Vec<(u32, Op)>, Vec<u32>),
    /// The rates, then each rate's slope by its own state.
    rates: (Vec<(u32, Op)>, Vec<u32>, Vec<u32>),
    u_a: Option<(Vec<(u32, Op)>, u32)>,
    /// Which inputs the commands, the rates and u_a read.
    reads: Vec<bool>,
}

/// The laws compiled most recently, by their parameters written out: a law
/// is validated, built and run from the same parameters, and compiled once.
static COMPILED: Recent<String, Arc<Code>> = Recent::new(8);

/// The single link's input table: `t`, `theta_d`, then [`MEASURED`] (the
/// order of [`Measurement::values`]).
static LINK_INPUTS: std::sync::LazyLock<Vec<String>> = std::sync::LazyLock::new(|| {
    ["t", "theta_d"]
        .into_iter()
        .chain(MEASURED.iter().map(|s| s.name))
        .map(String::from)
        .collect()
});

impl Program {
    /// Compiles the law of `p` (once for the most recent laws), or says
    /// which expression is wrong, where.
    pub fn compile(p: &ExpressionParams) -> Result<Program, ExprError> {
        Self::compile_on(&p.source(), &LINK_INPUTS, format!("{p:?}"))
    }

    /// Compiles the law `src` reading the input table `inputs` by name
    /// (values in that order, then the states); `key` names the law and its
    /// table for the cache of recent laws.
    pub(crate) fn compile_on(
        src: &Source<'_>,
        inputs: &[String],
        key: String,
    ) -> Result<Program, ExprError> {
        let code = COMPILED.get_or_try(key, || Self::code(src, inputs).map(Arc::new))?;
        let values = RefCell::new(code.values.clone());
        Ok(Program { code, values })
    }

    fn code(p: &Source<'_>, inputs: &[String]) -> Result<Code, ExprError> {
        let n_states = p.states.len();
        let n_inputs = inputs.len();
        let mut names: HashMap<String, Meaning> = HashMap::new();
        for (i, n) in inputs.iter().enumerate() {
            names.insert(n.clone(), Meaning::Node(i as u32));
        }
        let mut graph = Graph::new(n_inputs + n_states);
        let clash = |field: String, n: &str| ExprError {
            field,
            pos: 0,
            message: format!("`{n}` is already the name of a measured signal, param, def or state"),
        };
        let bad_name = |field: String, n: &str| ExprError {
            field,
            pos: 0,
            message: format!("`{n}` is not a name (letters, digits and _, not first a digit)"),
        };
        let is_name = |n: &str| {
            n.chars()
                .next()
                .is_some_and(|c| c.is_alphabetic() || c == '_')
                && n.chars().all(|c| c.is_alphanumeric() || c == '_')
                && n != "pi"
        };
        for (k, (n, _)) in p.states.iter().enumerate() {
            if !is_name(n) {
                return Err(bad_name(format!("states.{n}"), n));
            }
            if names
                .insert(n.clone(), Meaning::Node((n_inputs + k) as u32))
                .is_some()
            {
                return Err(clash(format!("states.{n}"), n));
            }
        }
        for (n, x) in p.params {
            if !is_name(n) {
                return Err(bad_name(format!("params.{n}"), n));
            }
            let c = graph.constant(*x);
            if names.insert(n.clone(), Meaning::Node(c)).is_some() {
                return Err(clash(format!("params.{n}"), n));
            }
        }
        for n in p.defs.keys() {
            if !is_name(n) {
                return Err(bad_name(format!("defs.{n}"), n));
            }
            if names.insert(n.clone(), Meaning::Def(n.clone())).is_some() {
                return Err(clash(format!("defs.{n}"), n));
            }
        }
        let mut c = Compiler {
            graph,
            names,
            defs: p.defs,
            done: HashMap::new(),
            nesting: 0,
        };
        // Every def compiles (and is checked) even if nothing reads it.
        for n in p.defs.keys() {
            c.name(n, 0, &format!("defs.{n}"))?;
        }
        let mut commands = Vec::with_capacity(p.commands.len());
        for (field, src) in &p.commands {
            commands.push(c.source(src, field)?);
        }
        let mut rates = Vec::with_capacity(n_states);
        for (n, s) in p.states {
            rates.push(c.source(&s.rate, &format!("states.{n}.rate"))?);
        }
        let slopes: Vec<u32> = rates
            .iter()
            .enumerate()
            .map(|(k, &r)| c.graph.slope(r, (n_inputs + k) as u32, &mut HashMap::new()))
            .collect();
        let u_a = match c.names.get("u_a") {
            Some(Meaning::Def(_)) if p.records_u_a => c.done.get("u_a").copied().flatten(),
            _ => None,
        };
        let outputs: Vec<u32> = commands.iter().chain(&rates).chain(&u_a).copied().collect();
        let need = c.graph.needed(&outputs);
        let g = c.graph;
        let mut values: Vec<f64> = g
            .nodes
            .iter()
            .map(|n| match n {
                Node::Const(x) => *x,
                _ => 0.0,
            })
            .collect();
        for (k, s) in p.states.values().enumerate() {
            values[n_inputs + k] = s.initial;
        }
        let both: Vec<u32> = rates.iter().chain(&slopes).copied().collect();
        Ok(Code {
            n_inputs,
            state_names: p.states.keys().cloned().collect(),
            initial: p.states.values().map(|s| s.initial).collect(),
            commands: (g.schedule(&commands), commands),
            rates: (g.schedule(&both), rates, slopes),
            u_a: u_a.map(|i| (g.schedule(&[i]), i)),
            values,
            reads: need[..n_inputs].to_vec(),
        })
    }

    /// A law of `n` commands that are NaN.
    pub(crate) fn nan(n: usize) -> Program {
        Program {
            code: Arc::new(Code {
                n_inputs: 0,
                state_names: Vec::new(),
                initial: Vec::new(),
                values: vec![f64::NAN],
                commands: (Vec::new(), vec![0; n]),
                rates: (Vec::new(), Vec::new(), Vec::new()),
                u_a: None,
                reads: Vec::new(),
            }),
            values: RefCell::new(vec![f64::NAN]),
        }
    }

    /// Runs `ops` at the inputs and states `x` and hands the values to
    /// `read`.
    fn run<T>(
        &self,
        inputs: &[f64],
        x: &[f64],
        ops: &[(u32, Op)],
        read: impl FnOnce(&[f64]) -> T,
    ) -> T {
        let mut v = self.values.borrow_mut();
        let n = self.code.n_inputs;
        if v.len() >= n + x.len() && inputs.len() == n {
            v[..n].copy_from_slice(inputs);
            v[n..n + x.len()].copy_from_slice(x);
        }
        for &(i, op) in ops {
            v[i as usize] = op.apply(&v);
        }
        read(&v)
    }

    /// The state names, in the order of `x`.
    pub(crate) fn names_of_states(&self) -> &[String] {
        &self.code.state_names
    }

    /// The states at the start of a run.
    pub(crate) fn initial_states(&self) -> &[f64] {
        &self.code.initial
    }

    /// Which values of the input table the law reads.
    pub(crate) fn reads_inputs(&self) -> &[bool] {
        &self.code.reads
    }

    /// The commands at the inputs and states `x`, written to `out`.
    pub(crate) fn commands_at(&self, inputs: &[f64], x: &[f64], out: &mut [f64]) {
        let (ops, nodes) = &self.code.commands;
        self.run(inputs, x, ops, |v| {
            for (o, &k) in out.iter_mut().zip(nodes) {
                *o = v[k as usize];
            }
        });
    }

    /// The rates at the inputs and states `x`, written to `rates`, and each
    /// rate's slope by its own state, to `slopes`.
    pub(crate) fn rates_at(
        &self,
        inputs: &[f64],
        x: &[f64],
        rates: &mut [f64],
        slopes: &mut [f64],
    ) {
        let (ops, r, s) = &self.code.rates;
        self.run(inputs, x, ops, |v| {
            for (o, &k) in rates.iter_mut().zip(r) {
                *o = v[k as usize];
            }
            for (o, &k) in slopes.iter_mut().zip(s) {
                *o = v[k as usize];
            }
        });
    }
}

impl Law for Program {
    fn state_names(&self) -> Vec<String> {
        self.code.state_names.clone()
    }

    fn initial(&self) -> Vec<f64> {
        self.code.initial.clone()
    }

    fn command(&self, m: &Measurement, x: &[f64]) -> FmResult<f64> {
        let mut u = [f64::NAN];
        self.commands_at(&m.values(), x, &mut u);
        Ok(u[0])
    }

    fn reads(&self) -> Signals {
        Signals::matching(|i| self.code.reads.get(2 + i).copied().unwrap_or(true))
    }

    fn rates(&self, m: &Measurement, x: &[f64], out: &mut [f64]) -> FmResult<()> {
        let (ops, rates, _) = &self.code.rates;
        self.run(&m.values(), x, ops, |v| {
            for (o, &r) in out.iter_mut().zip(rates) {
                *o = v[r as usize];
            }
        });
        Ok(())
    }

    fn slopes(&self, _m: &Measurement, _x: &[f64], _r: &[f64], out: &mut [f64]) -> FmResult<()> {
        // Evaluated by `rates` at the same (m, x), which the controller
        // always calls first.
        let v = self.values.borrow();
        for (o, &s) in out.iter_mut().zip(&self.code.rates.2) {
            *o = v[s as usize];
        }
        Ok(())
    }

    fn has_u_a(&self) -> bool {
        self.code.u_a.is_some()
    }

    fn u_a(&self, m: &Measurement, x: &[f64]) -> f64 {
        match &self.code.u_a {
            Some((ops, out)) => self.run(&m.values(), x, ops, |v| v[*out as usize]),
            None => f64::NAN,
        }
    }
}

impl ExpressionParams {
    /// A law from its parts, as `&str`s (the built-in laws' restatements).
    pub(crate) fn with(
        command: &str,
        params: &[(&str, f64)],
        defs: &[(&str, &str)],
        states: &[(&str, &str, f64)],
    ) -> Self {
        ExpressionParams {
            command: command.to_string(),
            params: params.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            defs: defs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            states: states
                .iter()
                .map(|(k, rate, x0)| {
                    let spec = StateSpec {
                        rate: rate.to_string(),
                        initial: *x0,
                    };
                    (k.to_string(), spec)
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, meas, reads_only_what_it_declares, signal_names};
    use super::*;
    use crate::schema::Params;

    fn law(command: &str, params: &[(&str, f64)], defs: &[(&str, &str)]) -> ExpressionParams {
        ExpressionParams::with(command, params, defs, &[])
    }

    fn eval(p: &ExpressionParams, m: &Measurement) -> f64 {
        Program::compile(p).unwrap().command(m, &[]).unwrap()
    }

    #[test]
    fn expressions_evaluate_as_written() {
        let m = Measurement {
            t: 0.5,
            theta_d: 0.25,
            ..meas(0.75, -2.0, 0.125, 0.25)
        };
        let cases: &[(&str, f64)] = &[
            ("1 + 2*3", 7.0),
            ("-2^2", -4.0),
            ("2^3^2", 512.0),
            ("(1 + 2)*3", 9.0),
            ("10/4/5", 0.5),
            ("1.5e1 + .5 - 2E-1", 15.3),
            ("theta - theta_d", 0.5),
            ("abs(theta_dot) + sign(theta_dot)", 1.0),
            ("min(theta, tip) + max(theta, tip)", 0.875),
            ("sqrt(16) + exp(0) + log(1)", 5.0),
            ("sat(theta_dot) + sat(0.5) + clip(theta, 0, 0.5)", 0.0),
            ("tanh(0) + sin(0) + cos(0)", 1.0),
            ("2^0.5 * 2^0.5", 2.0),
            ("t*pi", 0.5 * std::f64::consts::PI),
            ("kp*e", 1.5),
        ];
        for (src, want) in cases {
            let p = law(src, &[("kp", 3.0)], &[("e", "theta - theta_d")]);
            assert_rel(eval(&p, &m), *want, 1e-15, src);
        }
    }

    fn refused(p: &ExpressionParams) -> (String, String) {
        match p.validate("controller") {
            Err(FmError::InvalidParameter {
                name,
                value,
                reason,
            }) => (name, format!("{value} {reason}")),
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }

    /// Laws past [`MAX_DEPTH`], each of which overflowed the stack (a
    /// SIGSEGV) before the limit: refused by name, on a thread with a
    /// quarter of a sweep worker's stack. Laws at the limit compile there
    /// and evaluate as written.
    #[test]
    fn laws_past_the_depth_limit_are_refused_and_laws_at_it_run() {
        let deep = |open: &str, close: &str, k: usize| {
            format!("{}theta{}", open.repeat(k), close.repeat(k))
        };
        let sum = |k: usize| vec!["theta"; k].join(" + ");
        let chain: Vec<(String, String)> = (1..10_000)
            .map(|k| (format!("x{k}"), format!("x{} + 1", k - 1)))
            .chain([("x0".to_string(), "theta".to_string())])
            .collect();
        let mut chained = law("x9999", &[], &[]);
        chained.defs = chain.into_iter().collect();
        let rate = ExpressionParams::with(
            "x",
            &[],
            &[],
            &[("x", &format!("{}theta", "-".repeat(30_000)), 0.0)],
        );
        let past = [
            ("controller.command", law(&deep("(", ")", 8000), &[], &[])),
            (
                "controller.command",
                law(&deep("abs(", ")", 8000), &[], &[]),
            ),
            (
                "controller.command",
                law(&format!("{}theta", "-".repeat(20_000)), &[], &[]),
            ),
            ("controller.command", law(&sum(100_000), &[], &[])),
            ("controller.command", law(&sum(MAX_DEPTH + 2), &[], &[])),
            ("controller.defs.x", chained),
            ("controller.states.x.rate", rate),
        ];
        let at = [
            (law(&deep("(", ")", MAX_DEPTH - 1), &[], &[]), 0.5),
            (law(&deep("abs(", ")", MAX_DEPTH), &[], &[]), 0.5),
            (
                law(&format!("{}theta", "-".repeat(MAX_DEPTH)), &[], &[]),
                0.5,
            ),
            (
                law(&sum(MAX_DEPTH + 1), &[], &[]),
                0.5 * (MAX_DEPTH + 1) as f64,
            ),
        ];
        std::thread::Builder::new()
            .stack_size(512 << 10)
            .spawn(move || {
                for (i, (field, p)) in past.iter().enumerate() {
                    // A chain of definitions fails in the one past the limit.
                    let (name, msg) = refused(p);
                    assert!(name.starts_with(field), "case {i}: {name}");
                    let limit = format!("nests deeper than {MAX_DEPTH} levels");
                    assert!(msg.contains(&limit), "case {i}: {msg}");
                }
                let m = Measurement {
                    theta: 0.5,
                    ..Measurement::ZERO
                };
                for (i, (p, want)) in at.iter().enumerate() {
                    assert_eq!(eval(p, &m), *want, "case {i}");
                }
            })
            .unwrap()
            .join()
            .unwrap();
    }

    /// Random laws around the depth limit, built from `abs(E)`, `-abs(E)`
    /// and `E + 1` (one, two and one levels): each compiles if and only if
    /// its depth is at most [`MAX_DEPTH`], to the value of the same steps
    /// taken by hand, and none overflows a 512 KiB stack.
    #[test]
    fn random_laws_compile_exactly_up_to_the_depth_limit() {
        std::thread::Builder::new()
            .stack_size(512 << 10)
            .spawn(|| {
                let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
                let mut next = move || {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    seed
                };
                let m = Measurement {
                    theta: -0.25,
                    ..Measurement::ZERO
                };
                let (mut accepted, mut refused_count) = (0, 0);
                for case in 0..60 {
                    let steps = (MAX_DEPTH - 40) + (next() % 80) as usize;
                    let (mut src, mut depth, mut value) = ("theta".to_string(), 0, -0.25_f64);
                    while depth < steps {
                        match next() % 3 {
                            0 => {
                                src = format!("abs({src})");
                                (depth, value) = (depth + 1, value.abs());
                            }
                            1 => {
                                src = format!("-abs({src})");
                                (depth, value) = (depth + 2, -value.abs());
                            }
                            _ => {
                                src = format!("{src} + 1");
                                (depth, value) = (depth + 1, value + 1.0);
                            }
                        }
                    }
                    let p = law(&src, &[], &[]);
                    match Program::compile(&p) {
                        Ok(prog) => {
                            assert!(depth <= MAX_DEPTH, "case {case}: depth {depth} accepted");
                            assert_eq!(prog.command(&m, &[]).unwrap(), value, "case {case}");
                            accepted += 1;
                        }
                        Err(e) => {
                            assert!(depth > MAX_DEPTH, "case {case}: depth {depth}: {e:?}");
                            assert!(e.message.contains("nests deeper"), "case {case}: {e:?}");
                            refused_count += 1;
                        }
                    }
                }
                assert!(
                    accepted > 10 && refused_count > 10,
                    "{accepted} {refused_count}"
                );
            })
            .unwrap()
            .join()
            .unwrap();
    }

    /// A law is compiled once for its validation, its build and its runs:
    /// the copies share the code and keep their own values.
    #[test]
    fn a_law_is_compiled_once_and_its_copies_keep_their_own_values() {
        let p = ExpressionParams::with("x", &[("k", 2.0)], &[], &[("x", "-k*x + theta", 1.0)]);
        let (a, b) = (Program::compile(&p).unwrap(), Program::compile(&p).unwrap());
        assert!(Arc::ptr_eq(&a.code, &b.code));
        let m = Measurement {
            theta: 0.5,
            ..Measurement::ZERO
        };
        assert_eq!(a.command(&m, &[3.0]).unwrap(), 3.0);
        assert_eq!(b.command(&m, &[-1.0]).unwrap(), -1.0);
        let mut r = [0.0];
        a.rates(&m, &[3.0], &mut r).unwrap();
        assert_eq!(r[0], -2.0 * 3.0 + 0.5);
        let mut q = p.clone();
        q.params.insert("k".to_string(), 3.0);
        let c = Program::compile(&q).unwrap();
        assert!(!Arc::ptr_eq(&a.code, &c.code));
        c.rates(&m, &[3.0], &mut r).unwrap();
        assert_eq!(r[0], -3.0 * 3.0 + 0.5);
    }

    #[test]
    fn bad_expressions_are_refused_with_the_column_of_the_error() {
        let cases: &[(ExpressionParams, &str, &str)] = &[
            (
                law("kp*thta", &[("kp", 1.0)], &[]),
                "controller.command",
                "column 4: unknown name `thta`",
            ),
            (
                law("1 +", &[], &[]),
                "controller.command",
                "column 4: expected a number",
            ),
            (
                law("(theta", &[], &[]),
                "controller.command",
                "column 7: expected `)`",
            ),
            (
                law("theta theta", &[], &[]),
                "controller.command",
                "column 7: expected an operator",
            ),
            (
                law("theta + 1e999", &[], &[]),
                "controller.command",
                "column 9: a constant that is inf",
            ),
            (
                law("theta * (0*1e999)", &[], &[]),
                "controller.command",
                "column 12: a constant that is inf",
            ),
            (
                law("theta * sqrt(-1)", &[], &[]),
                "controller.command",
                "column 9: a constant that is NaN",
            ),
            (
                law("10^400 * theta", &[], &[]),
                "controller.command",
                "column 3: a constant that is inf",
            ),
            (
                law("clip(theta, 1, -1)", &[], &[]),
                "controller.command",
                "column 1: clip's lower bound 1 is above its upper bound -1",
            ),
            (
                law("theta / g", &[("g", 0.0)], &[]),
                "controller.command",
                "column 7: division by a constant that is 0",
            ),
            (
                law("theta / (g - 1)", &[("g", 1.0)], &[]),
                "controller.command",
                "column 7: division",
            ),
            (
                law("foo(theta)", &[], &[]),
                "controller.command",
                "column 1: unknown function `foo`",
            ),
            (
                law("min(theta)", &[], &[]),
                "controller.command",
                "`min` takes 2 argument(s), given 1",
            ),
            (
                law("theta $ 2", &[], &[]),
                "controller.command",
                "column 7: unexpected character `$`",
            ),
            (
                law("theta + \u{0}", &[], &[]),
                "controller.command",
                "column 9: unexpected character `\\0`",
            ),
            (
                law("a", &[], &[("a", "b"), ("b", "2*a")]),
                "controller.defs.b",
                "column 3: `a` is defined in terms of itself",
            ),
            (
                law("0", &[], &[("a", "theta +")]),
                "controller.defs.a",
                "column 8: expected",
            ),
            (
                law("0", &[("theta", 1.0)], &[]),
                "controller.params.theta",
                "already the name",
            ),
            (
                law("0", &[("1x", 1.0)], &[]),
                "controller.params.1x",
                "is not a name",
            ),
            (
                law("0", &[("k", f64::NAN)], &[]),
                "controller.params.k",
                "finite",
            ),
            (
                ExpressionParams::with("0", &[], &[], &[("x", "x + y", 0.0)]),
                "controller.states.x.rate",
                "column 5: unknown name `y`",
            ),
        ];
        for (p, name, text) in cases {
            let (n, msg) = refused(p);
            assert_eq!(&n, name, "{msg}");
            assert!(msg.contains(text), "{name}: {msg}");
        }
        // The unknown name lists the known ones.
        let (_, msg) = refused(&law("thta", &[], &[]));
        assert!(
            msg.contains("theta_dot") && msg.contains("root_shear"),
            "{msg}"
        );
    }

    #[test]
    fn rates_and_their_slopes_by_the_own_state_are_exact() {
        let p = ExpressionParams::with(
            "x + y",
            &[("a", 2.0)],
            &[],
            &[
                ("x", "a*theta - 3*x + y^2", 0.5),
                (
                    "y",
                    "sin(y)*theta_dot + min(y, tip) + clip(x*y, -1, 1)",
                    -0.25,
                ),
            ],
        );
        let prog = Program::compile(&p).unwrap();
        let m = meas(0.5, 1.5, 0.1, 0.0);
        let x = [0.5, -0.25];
        let mut r = [0.0; 2];
        let mut s = [0.0; 2];
        prog.rates(&m, &x, &mut r).unwrap();
        prog.slopes(&m, &x, &r, &mut s).unwrap();
        let (xa, ya) = (x[0], x[1]);
        assert_rel(r[0], 2.0 * 0.5 - 3.0 * xa + ya * ya, 1e-15, "rate x");
        assert_rel(
            r[1],
            ya.sin() * 1.5 + ya.min(0.1) + (xa * ya).clamp(-1.0, 1.0),
            1e-15,
            "rate y",
        );
        assert_eq!(s[0], -3.0);
        // d/dy: cos(y) theta_dot + 1 (y < tip) + x (|x y| < 1).
        assert_rel(s[1], ya.cos() * 1.5 + 1.0 + xa, 1e-15, "slope y");
        assert_eq!(prog.state_names(), ["x", "y"]);
        assert_eq!(prog.initial(), [0.5, -0.25]);
    }

    /// A law reads the signals its command, rates and u_a name (a held
    /// one too), the paper's laws restated read what the built-ins read,
    /// and given NaN for every other signal a law runs to the same bits.
    #[test]
    fn a_law_reads_what_it_names() {
        let p = ExpressionParams::with(
            "kp*tip_slope + x",
            &[("kp", 2.0)],
            &[("u_a", "root_shear")],
            &[("x", "tau_last - x", 0.0)],
        );
        let prog = Program::compile(&p).unwrap();
        assert_eq!(
            signal_names(prog.reads()),
            ["tip_slope", "root_shear", "tau_last"]
        );
        use super::super::ControllerConfig as C;
        for c in [C::paper_proposed(), C::paper_pid(), C::paper_adaptive()] {
            let restated = c.restated().unwrap();
            let (mut full, mut part) = (restated.build(), restated.build());
            let built = c.build("c").unwrap();
            assert_eq!(
                signal_names(part.reads()),
                signal_names(built.reads()),
                "{c:?}"
            );
            reads_only_what_it_declares(&mut *full, &mut *part, &format!("{c:?}"));
        }
    }

    #[test]
    fn parameters_fold_and_common_terms_are_shared() {
        // 2*kp*kp folds to a constant; (theta - theta_d) appears once.
        let p = law(
            "2*kp*kp*(theta - theta_d) + (theta - theta_d)",
            &[("kp", 3.0)],
            &[],
        );
        let prog = Program::compile(&p).unwrap();
        assert_eq!(prog.code.commands.0.len(), 3, "{:?}", prog.code.commands.0);
    }

    #[test]
    fn states_take_a_table_or_a_pair_and_round_trip() {
        let t: ExpressionParams = serde_json::from_str(
            r#"{"command": "-kp*x", "params": {"kp": 2.0},
                "states": {"x": {"rate": "theta", "initial": 1.0},
                           "y": ["2*theta", 0.5], "z": {"rate": "0"}}}"#,
        )
        .unwrap();
        assert_eq!(
            t.states["x"],
            StateSpec {
                rate: "theta".into(),
                initial: 1.0
            }
        );
        assert_eq!(
            t.states["y"],
            StateSpec {
                rate: "2*theta".into(),
                initial: 0.5
            }
        );
        assert_eq!(t.states["z"].initial, 0.0);
        let back: ExpressionParams =
            serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
        assert_eq!(back, t);
    }
}
