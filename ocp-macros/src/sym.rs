//! The expression graph: hash-consed nodes, simplification on construction,
//! symbolic forward and reverse derivatives, substitution and operation counts.
//!
//! Every node is stored once (`Graph::intern`), so common subexpressions are
//! shared by construction and the emitter needs no separate CSE pass. The
//! constructors (`add`, `mul`, ...) fold constants and apply the usual
//! identities, so a derivative that is zero is the node `0` and is known to be
//! a structural zero at compile time.

use std::collections::HashMap;

/// Index of a node in a [`Graph`].
pub type Id = u32;

/// The unary operations of the graph, in the order of `functions::UNARY`, which has their
/// names, values and derivatives.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Op1 {
    Neg,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Sqrt,
    Abs,
}

/// Binary operations.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Op2 {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Atan2,
}

/// Comparisons, for the condition of a [`Node::Select`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Cmp {
    Lt,
    Le,
    Gt,
    Ge,
}

impl Cmp {
    pub fn eval(self, a: f64, b: f64) -> bool {
        match self {
            Cmp::Lt => a < b,
            Cmp::Le => a <= b,
            Cmp::Gt => a > b,
            Cmp::Ge => a >= b,
        }
    }
}

/// One node of the graph. Constants are stored by their bit pattern so that
/// nodes can be hashed.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    Const(u64),
    /// An input: index into the concatenated (state, control, parameter) vector.
    Var(u32),
    Unary(Op1, Id),
    Binary(Op2, Id, Id),
    Powi(Id, i32),
    /// `if a cmp b { t } else { e }`, differentiated along the branch taken.
    Select(Cmp, Id, Id, Id, Id),
}

/// A hash-consed expression graph.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
}

impl Graph {
    pub fn new() -> Self {
        let mut g = Graph::default();
        // Ids 0 and 1 are always the constants 0 and 1.
        g.intern(Node::Const(0f64.to_bits()));
        g.intern(Node::Const(1f64.to_bits()));
        g
    }

    pub const ZERO: Id = 0;
    pub const ONE: Id = 1;

    pub fn node(&self, id: Id) -> Node {
        self.nodes[id as usize]
    }

    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = self.nodes.len() as Id;
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    /// The value of a constant node, if it is one.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    pub fn constant(&mut self, v: f64) -> Id {
        // -0.0 and 0.0 are one node.
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Node::Const(v.to_bits()))
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Forgets every node from `len` on (an abandoned derivation).
    pub fn truncate(&mut self, len: usize) {
        for node in self.nodes.drain(len..) {
            self.index.remove(&node);
        }
    }

    pub fn var(&mut self, index: usize) -> Id {
        self.intern(Node::Var(index as u32))
    }

    pub fn add(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x + y),
            (Some(0.0), _) => return b,
            (_, Some(0.0)) => return a,
            _ => {}
        }
        if let Node::Unary(Op1::Neg, c) = self.node(b) {
            return self.sub(a, c);
        }
        if let Node::Unary(Op1::Neg, c) = self.node(a) {
            return self.sub(b, c);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Binary(Op2::Add, a, b))
    }

    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if a == b {
            return Self::ZERO;
        }
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x - y),
            (Some(0.0), _) => return self.neg(b),
            (_, Some(0.0)) => return a,
            _ => {}
        }
        if let Node::Unary(Op1::Neg, c) = self.node(b) {
            return self.add(a, c);
        }
        self.intern(Node::Binary(Op2::Sub, a, b))
    }

    pub fn neg(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(bits) => self.constant(-f64::from_bits(bits)),
            Node::Unary(Op1::Neg, c) => c,
            Node::Binary(Op2::Sub, x, y) => self.sub(y, x),
            _ => self.intern(Node::Unary(Op1::Neg, a)),
        }
    }

    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => return self.constant(x * y),
            (Some(0.0), _) | (_, Some(0.0)) => return Self::ZERO,
            (Some(1.0), _) => return b,
            (_, Some(1.0)) => return a,
            (Some(-1.0), _) => return self.neg(b),
            (_, Some(-1.0)) => return self.neg(a),
            _ => {}
        }
        if a == b {
            return self.powi(a, 2);
        }
        // Pull negations out so that `-a * b` and `a * -b` share `a * b`.
        if let Node::Unary(Op1::Neg, c) = self.node(a) {
            let p = self.mul(c, b);
            return self.neg(p);
        }
        if let Node::Unary(Op1::Neg, c) = self.node(b) {
            let p = self.mul(a, c);
            return self.neg(p);
        }
        // Constants first, and folded together: c1 * (c2 * x) = (c1 c2) * x.
        let (a, b) = match (self.as_const(a), self.as_const(b)) {
            (None, Some(_)) => (b, a),
            _ if self.as_const(a).is_none() && a > b => (b, a),
            _ => (a, b),
        };
        if let (Some(c1), Node::Binary(Op2::Mul, x, y)) = (self.as_const(a), self.node(b)) {
            if let Some(c2) = self.as_const(x) {
                let c = self.constant(c1 * c2);
                return self.mul(c, y);
            }
        }
        self.intern(Node::Binary(Op2::Mul, a, b))
    }

    pub fn div(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) if y != 0.0 => return self.constant(x / y),
            (Some(0.0), _) => return Self::ZERO,
            (_, Some(1.0)) => return a,
            (_, Some(-1.0)) => return self.neg(a),
            _ => {}
        }
        if a == b {
            return Self::ONE;
        }
        self.intern(Node::Binary(Op2::Div, a, b))
    }

    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if n == 0 {
            return Self::ONE;
        }
        if n == 1 {
            return a;
        }
        match self.node(a) {
            Node::Const(bits) => self.constant(f64::from_bits(bits).powi(n)),
            Node::Powi(b, m) => self.powi(b, m * n),
            _ => self.intern(Node::Powi(a, n)),
        }
    }

    pub fn pow(&mut self, a: Id, b: Id) -> Id {
        if let Some(e) = self.as_const(b) {
            if e.fract() == 0.0 && e.abs() <= 64.0 {
                return self.powi(a, e as i32);
            }
            if e == 0.5 {
                return self.unary(Op1::Sqrt, a);
            }
        }
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x.powf(y));
        }
        self.intern(Node::Binary(Op2::Pow, a, b))
    }

    pub fn atan2(&mut self, y: Id, x: Id) -> Id {
        if let (Some(a), Some(b)) = (self.as_const(y), self.as_const(x)) {
            return self.constant(a.atan2(b));
        }
        self.intern(Node::Binary(Op2::Atan2, y, x))
    }

    pub fn binary(&mut self, op: Op2, a: Id, b: Id) -> Id {
        match op {
            Op2::Add => self.add(a, b),
            Op2::Sub => self.sub(a, b),
            Op2::Mul => self.mul(a, b),
            Op2::Div => self.div(a, b),
            Op2::Pow => self.pow(a, b),
            Op2::Atan2 => self.atan2(a, b),
        }
    }

    pub fn unary(&mut self, op: Op1, a: Id) -> Id {
        if op == Op1::Neg {
            return self.neg(a);
        }
        if let Some(x) = self.as_const(a) {
            return self.constant(op.eval(x));
        }
        self.intern(Node::Unary(op, a))
    }

    pub fn select(&mut self, cmp: Cmp, a: Id, b: Id, t: Id, e: Id) -> Id {
        if t == e {
            return t;
        }
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return if cmp.eval(x, y) { t } else { e };
        }
        self.intern(Node::Select(cmp, a, b, t, e))
    }

    /// The children of a node, in order.
    pub fn children(&self, id: Id) -> impl Iterator<Item = Id> {
        let (arr, n): ([Id; 4], usize) = match self.node(id) {
            Node::Const(_) | Node::Var(_) => ([0; 4], 0),
            Node::Unary(_, a) | Node::Powi(a, _) => ([a, 0, 0, 0], 1),
            Node::Binary(_, a, b) => ([a, b, 0, 0], 2),
            Node::Select(_, a, b, t, e) => ([a, b, t, e], 4),
        };
        arr.into_iter().take(n)
    }

    /// Nodes reachable from `roots`, children before parents.
    pub fn topo_order(&self, roots: &[Id]) -> Vec<Id> {
        let mut seen = vec![false; self.nodes.len()];
        let mut order = Vec::new();
        let mut stack: Vec<(Id, bool)> = roots.iter().rev().map(|&r| (r, false)).collect();
        while let Some((id, expanded)) = stack.pop() {
            if expanded {
                order.push(id);
                continue;
            }
            if seen[id as usize] {
                continue;
            }
            seen[id as usize] = true;
            stack.push((id, true));
            let kids: Vec<Id> = self.children(id).collect();
            for c in kids.into_iter().rev() {
                if !seen[c as usize] {
                    stack.push((c, false));
                }
            }
        }
        order
    }

    /// Number of operations (non-leaf nodes) needed to evaluate `roots` once,
    /// every shared subexpression counted once.
    pub fn dag_ops(&self, roots: &[Id]) -> usize {
        self.topo_order(roots).iter().filter(|&&id| !self.is_leaf(id)).count()
    }

    /// Number of operations if every root were evaluated as a tree, with no
    /// sharing at all: what a naive evaluation costs.
    pub fn tree_ops(&self, roots: &[Id]) -> u128 {
        let mut memo: HashMap<Id, u128> = HashMap::new();
        let order = self.topo_order(roots);
        for &id in &order {
            let own = if self.is_leaf(id) { 0 } else { 1 };
            let size = own + self.children(id).map(|c| memo[&c]).sum::<u128>();
            memo.insert(id, size);
        }
        roots.iter().map(|r| memo[r]).sum()
    }

    pub fn is_leaf(&self, id: Id) -> bool {
        matches!(self.node(id), Node::Const(_) | Node::Var(_))
    }

    /// Replace inputs by expressions: `subst[v]` is the node that variable `v`
    /// becomes (or `None` to keep it).
    pub fn substitute(&mut self, roots: &[Id], subst: &[Option<Id>]) -> Vec<Id> {
        let order = self.topo_order(roots);
        let mut map: HashMap<Id, Id> = HashMap::new();
        for id in order {
            let new = match self.node(id) {
                Node::Const(_) => id,
                Node::Var(v) => subst.get(v as usize).copied().flatten().unwrap_or(id),
                Node::Unary(op, a) => {
                    let a = map[&a];
                    self.unary(op, a)
                }
                Node::Binary(op, a, b) => {
                    let (a, b) = (map[&a], map[&b]);
                    self.binary(op, a, b)
                }
                Node::Powi(a, n) => {
                    let a = map[&a];
                    self.powi(a, n)
                }
                Node::Select(c, a, b, t, e) => {
                    let (a, b, t, e) = (map[&a], map[&b], map[&t], map[&e]);
                    self.select(c, a, b, t, e)
                }
            };
            map.insert(id, new);
        }
        roots.iter().map(|r| map[r]).collect()
    }

    /// The local partial derivatives of node `id` with respect to each of its
    /// children, in the order of [`Graph::children`]. A `Select`'s condition
    /// operands get zero: the derivative follows the branch taken.
    fn local_partials(&mut self, id: Id) -> Vec<Id> {
        match self.node(id) {
            Node::Const(_) | Node::Var(_) => vec![],
            Node::Unary(op, a) => {
                let d = op.derivative(self, a, id);
                vec![d]
            }
            Node::Powi(a, n) => {
                let c = self.constant(n as f64);
                let p = self.powi(a, n - 1);
                vec![self.mul(c, p)]
            }
            Node::Binary(op, a, b) => match op {
                Op2::Add => vec![Self::ONE, Self::ONE],
                Op2::Sub => vec![Self::ONE, self.constant(-1.0)],
                Op2::Mul => vec![b, a],
                Op2::Div => {
                    // d/da = 1/b, d/db = -(a/b)/b, reusing the quotient node.
                    let inv = self.div(Self::ONE, b);
                    let q = self.div(id, b);
                    vec![inv, self.neg(q)]
                }
                Op2::Pow => {
                    // d/da = b a^(b-1) = b (a^b / a); d/db = a^b ln a.
                    let q = self.div(id, a);
                    let da = self.mul(b, q);
                    let ln = self.unary(Op1::Ln, a);
                    vec![da, self.mul(id, ln)]
                }
                Op2::Atan2 => {
                    // atan2(y, x): d/dy = x / (x^2 + y^2), d/dx = -y / (x^2 + y^2).
                    let (y, x) = (a, b);
                    let x2 = self.powi(x, 2);
                    let y2 = self.powi(y, 2);
                    let r2 = self.add(x2, y2);
                    let dy = self.div(x, r2);
                    let ny = self.neg(y);
                    vec![dy, self.div(ny, r2)]
                }
            },
            Node::Select(c, a, b, _, _) => {
                let zero = Self::ZERO;
                let one = Self::ONE;
                let dt = self.select(c, a, b, one, zero);
                let de = self.select(c, a, b, zero, one);
                vec![zero, zero, dt, de]
            }
        }
    }

    /// Forward mode: `d roots / d var` for each var in `vars`.
    /// Returns a row-major `roots.len() x vars.len()` matrix of nodes.
    pub fn jacobian_forward(&mut self, roots: &[Id], vars: &[usize]) -> Vec<Vec<Id>> {
        let order = self.topo_order(roots);
        let mut jac = vec![vec![Self::ZERO; vars.len()]; roots.len()];
        for (j, &v) in vars.iter().enumerate() {
            let mut tangent: HashMap<Id, Id> = HashMap::new();
            for &id in &order {
                let d = match self.node(id) {
                    Node::Const(_) => Self::ZERO,
                    Node::Var(w) => {
                        if w as usize == v {
                            Self::ONE
                        } else {
                            Self::ZERO
                        }
                    }
                    Node::Select(c, a, b, t, e) => {
                        let (dt, de) = (tangent[&t], tangent[&e]);
                        self.select(c, a, b, dt, de)
                    }
                    _ => {
                        let kids: Vec<Id> = self.children(id).collect();
                        if kids.iter().all(|k| tangent[k] == Self::ZERO) {
                            Self::ZERO
                        } else {
                            let partials = self.local_partials(id);
                            let mut acc = Self::ZERO;
                            for (k, p) in kids.iter().zip(partials) {
                                let dk = tangent[k];
                                if dk != Self::ZERO {
                                    let term = self.mul(p, dk);
                                    acc = self.add(acc, term);
                                }
                            }
                            acc
                        }
                    }
                };
                tangent.insert(id, d);
            }
            for (i, r) in roots.iter().enumerate() {
                jac[i][j] = tangent[r];
            }
        }
        jac
    }

    /// Reverse mode: one adjoint sweep per root. Same result shape as
    /// [`Graph::jacobian_forward`].
    pub fn jacobian_reverse(&mut self, roots: &[Id], vars: &[usize]) -> Vec<Vec<Id>> {
        let mut jac = vec![vec![Self::ZERO; vars.len()]; roots.len()];
        for (i, &root) in roots.iter().enumerate() {
            let order = self.topo_order(&[root]);
            let mut adj: HashMap<Id, Id> = HashMap::new();
            adj.insert(root, Self::ONE);
            for &id in order.iter().rev() {
                let Some(&a) = adj.get(&id) else { continue };
                if a == Self::ZERO {
                    continue;
                }
                match self.node(id) {
                    Node::Const(_) | Node::Var(_) => {}
                    Node::Select(c, x, y, t, e) => {
                        let zero = Self::ZERO;
                        let at = self.select(c, x, y, a, zero);
                        let ae = self.select(c, x, y, zero, a);
                        self.accumulate(&mut adj, t, at);
                        self.accumulate(&mut adj, e, ae);
                    }
                    _ => {
                        let kids: Vec<Id> = self.children(id).collect();
                        let partials = self.local_partials(id);
                        for (k, p) in kids.into_iter().zip(partials) {
                            let contrib = self.mul(a, p);
                            self.accumulate(&mut adj, k, contrib);
                        }
                    }
                }
            }
            for (j, &v) in vars.iter().enumerate() {
                let var_node = self.index.get(&Node::Var(v as u32)).copied();
                if let Some(vn) = var_node {
                    jac[i][j] = adj.get(&vn).copied().unwrap_or(Self::ZERO);
                }
            }
        }
        jac
    }

    /// Whether a `Select` is among the nodes `roots` depend on.
    fn has_select(&self, roots: &[Id]) -> bool {
        self.topo_order(roots).into_iter().any(|id| matches!(self.node(id), Node::Select(..)))
    }

    fn accumulate(&mut self, adj: &mut HashMap<Id, Id>, node: Id, contrib: Id) {
        if contrib == Self::ZERO {
            return;
        }
        let cur = adj.get(&node).copied().unwrap_or(Self::ZERO);
        let sum = self.add(cur, contrib);
        adj.insert(node, sum);
    }

    /// The Jacobian by whichever mode gives the fewer operations together
    /// with `also` (the function values, evaluated alongside).
    /// Through a `Select` only forward mode is exact: reverse mode sends
    /// a zero adjoint into the branch not taken, and zero times that
    /// branch's partials is NaN where they are infinite (`v / w` under
    /// `if abs(w) < small`, at `w = 0`).
    pub fn jacobian(&mut self, roots: &[Id], vars: &[usize], also: &[Id]) -> Vec<Vec<Id>> {
        let fwd = self.jacobian_forward(roots, vars);
        if self.has_select(roots) {
            return fwd;
        }
        let rev = self.jacobian_reverse(roots, vars);
        let count = |g: &Graph, j: &Vec<Vec<Id>>| {
            let mut all: Vec<Id> = also.to_vec();
            all.extend(j.iter().flatten().copied());
            g.dag_ops(&all)
        };
        if count(self, &rev) < count(self, &fwd) {
            rev
        } else {
            fwd
        }
    }

    /// The Hessian of the scalar `f` in `vars`, forward over reverse: one
    /// adjoint sweep for the gradient (tangent sweeps where `f` has a
    /// `Select`, as in [`Graph::jacobian`]), then one tangent sweep of it
    /// per variable. Row-major and symmetric; only the lower triangle
    /// (`[i][j]`, `j <= i`) is filled, the rest is zero.
    pub fn hessian(&mut self, f: Id, vars: &[usize]) -> Vec<Vec<Id>> {
        let grad = if self.has_select(&[f]) {
            self.jacobian_forward(&[f], vars).swap_remove(0)
        } else {
            self.jacobian_reverse(&[f], vars).swap_remove(0)
        };
        let mut h = self.jacobian_forward(&grad, vars);
        for (i, row) in h.iter_mut().enumerate() {
            for entry in row.iter_mut().skip(i + 1) {
                *entry = Self::ZERO;
            }
        }
        h
    }

    /// Evaluates nodes numerically at `inputs` (a reference for the tests).
    #[cfg(test)]
    pub fn eval(&self, roots: &[Id], inputs: &[f64]) -> Vec<f64> {
        let order = self.topo_order(roots);
        let mut val: HashMap<Id, f64> = HashMap::new();
        for id in order {
            let v = match self.node(id) {
                Node::Const(bits) => f64::from_bits(bits),
                Node::Var(i) => inputs[i as usize],
                Node::Unary(op, a) => op.eval(val[&a]),
                Node::Powi(a, n) => val[&a].powi(n),
                Node::Binary(op, a, b) => eval_op2(op, val[&a], val[&b]),
                Node::Select(c, a, b, t, e) => {
                    if c.eval(val[&a], val[&b]) {
                        val[&t]
                    } else {
                        val[&e]
                    }
                }
            };
            val.insert(id, v);
        }
        roots.iter().map(|r| val[r]).collect()
    }
}

#[cfg(test)]
pub fn eval_op2(op: Op2, a: f64, b: f64) -> f64 {
    match op {
        Op2::Add => a + b,
        Op2::Sub => a - b,
        Op2::Mul => a * b,
        Op2::Div => a / b,
        Op2::Pow => a.powf(b),
        Op2::Atan2 => a.atan2(b),
    }
}

#[cfg(test)]
mod simplify_tests;

#[cfg(test)]
mod tests;
