//! The graph's constructors simplify as they build: constants fold,
//! identities disappear, commutative operands take one order. These tests
//! pin each rule by the node it must return, and its value, because the
//! derivative tests only see values and a rule that stops firing changes
//! the emitted code's size (and which divisions are seen to be by zero)
//! without changing a single value.

use super::*;

fn graph_with_vars(n: usize) -> (Graph, Vec<Id>) {
    let mut g = Graph::new();
    let v = (0..n).map(|i| g.var(i)).collect();
    (g, v)
}

fn value(g: &mut Graph, id: Id) -> f64 {
    g.as_const(id).unwrap_or_else(|| panic!("node {id} is {:?}, not a constant", g.node(id)))
}

#[test]
fn comparisons_at_equality() {
    assert!(!Cmp::Lt.eval(1.0, 1.0) && Cmp::Lt.eval(0.0, 1.0));
    assert!(Cmp::Le.eval(1.0, 1.0) && !Cmp::Le.eval(2.0, 1.0));
    assert!(!Cmp::Gt.eval(1.0, 1.0) && Cmp::Gt.eval(2.0, 1.0));
    assert!(Cmp::Ge.eval(1.0, 1.0) && !Cmp::Ge.eval(0.0, 1.0));
    // A select on two constants is decided while building.
    let (mut g, v) = graph_with_vars(2);
    let one = g.constant(1.0);
    assert_eq!(g.select(Cmp::Le, one, one, v[0], v[1]), v[0]);
    assert_eq!(g.select(Cmp::Lt, one, one, v[0], v[1]), v[1]);
}

#[test]
fn constants_fold_to_their_values() {
    let mut g = Graph::new();
    let (a, b, quarter) = (g.constant(6.0), g.constant(4.0), g.constant(0.25));
    let cases = [
        (g.add(a, b), 10.0),
        (g.sub(a, b), 2.0),
        (g.mul(a, b), 24.0),
        (g.div(a, b), 1.5),
        (g.pow(a, quarter), 6f64.powf(0.25)),
        (g.powi(b, 3), 64.0),
        (g.atan2(a, b), 6f64.atan2(4.0)),
        (g.neg(a), -6.0),
        (g.unary(Op1::Sin, b), 4f64.sin()),
    ];
    for (i, (id, want)) in cases.into_iter().enumerate() {
        assert_eq!(value(&mut g, id), want, "case {i}");
    }
    // A constant divided by zero stays a division: lowering reports it.
    let zero = g.constant(0.0);
    let q = g.div(a, zero);
    assert_eq!(g.node(q), Node::Binary(Op2::Div, a, zero));
}

#[test]
fn identities_return_the_operand_itself() {
    let (mut g, v) = graph_with_vars(2);
    let (x, y) = (v[0], v[1]);
    let (zero, one) = (Graph::ZERO, Graph::ONE);
    let minus_one = g.constant(-1.0);
    let neg_x = g.neg(x);
    let neg_y = g.neg(y);
    assert_eq!(g.add(zero, x), x);
    assert_eq!(g.add(x, zero), x);
    assert_eq!(g.sub(x, zero), x);
    assert_eq!(g.sub(zero, x), neg_x);
    assert_eq!(g.sub(x, x), zero);
    assert_eq!(g.mul(zero, x), zero);
    assert_eq!(g.mul(x, zero), zero);
    assert_eq!(g.mul(one, x), x);
    assert_eq!(g.mul(x, one), x);
    assert_eq!(g.mul(minus_one, x), neg_x);
    assert_eq!(g.mul(x, minus_one), neg_x);
    assert_eq!(g.div(zero, x), zero);
    assert_eq!(g.div(x, one), x);
    assert_eq!(g.div(x, minus_one), neg_x);
    assert_eq!(g.neg(neg_x), x);
    let x_minus_y = g.sub(x, y);
    let y_minus_x = g.sub(y, x);
    assert_eq!(g.neg(x_minus_y), y_minus_x);
    // Negations move into subtractions.
    assert_eq!(g.add(x, neg_y), x_minus_y);
    assert_eq!(g.add(neg_x, y), y_minus_x);
    assert_eq!(g.node(neg_x), Node::Unary(Op1::Neg, x));
}

#[test]
fn powers_collapse() {
    let (mut g, v) = graph_with_vars(1);
    let x = v[0];
    assert_eq!(g.powi(x, 0), Graph::ONE);
    assert_eq!(g.powi(x, 1), x);
    let x2 = g.powi(x, 2);
    let x6 = g.powi(x, 6);
    assert_eq!(g.powi(x2, 3), x6);
    assert_eq!(g.mul(x, x), x2);
    // Integer and half exponents leave the general power.
    let three = g.constant(3.0);
    let x3 = g.powi(x, 3);
    assert_eq!(g.pow(x, three), x3);
    let half = g.constant(0.5);
    let root = g.unary(Op1::Sqrt, x);
    assert_eq!(g.pow(x, half), root);
    let third = g.constant(1.0 / 3.0);
    let p = g.pow(x, third);
    assert_eq!(g.node(p), Node::Binary(Op2::Pow, x, third));
    let big = g.constant(65.0);
    let p = g.pow(x, big);
    assert_eq!(g.node(p), Node::Binary(Op2::Pow, x, big));
    let y = g.atan2(x, three);
    assert_eq!(g.node(y), Node::Binary(Op2::Atan2, x, three));
}

#[test]
fn commutative_operands_take_one_order_and_constants_gather() {
    let (mut g, v) = graph_with_vars(2);
    let (x, y) = (v[0], v[1]);
    let (xy, yx) = (g.add(x, y), g.add(y, x));
    assert_eq!(xy, yx);
    let (xy, yx) = (g.mul(x, y), g.mul(y, x));
    assert_eq!(xy, yx);
    let (two, three, six) = (g.constant(2.0), g.constant(3.0), g.constant(6.0));
    let three_x = g.mul(x, three);
    assert_eq!(g.node(three_x), Node::Binary(Op2::Mul, three, x), "constant first");
    let six_x = g.mul(six, x);
    assert_eq!(g.mul(two, three_x), six_x, "2 (3 x) = 6 x");
    let neg_x = g.neg(x);
    let xy = g.mul(x, y);
    let neg_xy = g.neg(xy);
    assert_eq!(g.mul(neg_x, y), neg_xy);
    let neg_y = g.neg(y);
    assert_eq!(g.mul(x, neg_y), neg_xy);
}

#[test]
fn an_abandoned_derivation_is_forgotten() {
    let (mut g, v) = graph_with_vars(1);
    let before = g.len();
    let s = g.unary(Op1::Sin, v[0]);
    assert_eq!(g.len(), before + 1);
    g.truncate(before);
    assert_eq!(g.len(), before);
    // Interned again from scratch, not found in a stale index.
    let again = g.unary(Op1::Cos, v[0]);
    assert_eq!(again, s, "the freed id is reused");
    assert_eq!(g.node(again), Node::Unary(Op1::Cos, v[0]));
}

#[test]
fn the_jacobian_takes_the_cheaper_mode() {
    // One root of many variables: reverse mode is cheaper; many roots of
    // one variable: forward mode.
    let (mut g, v) = graph_with_vars(6);
    let mut prod = v[0];
    for &x in &v[1..] {
        let s = g.unary(Op1::Sin, x);
        prod = g.mul(prod, s);
    }
    let vars: Vec<usize> = (0..6).collect();
    let cost = |g: &Graph, j: &[Vec<Id>]| g.dag_ops(&j.iter().flatten().copied().collect::<Vec<_>>());
    let fwd = g.jacobian_forward(&[prod], &vars);
    let rev = g.jacobian_reverse(&[prod], &vars);
    let best = g.jacobian(&[prod], &vars, &[]);
    assert!(cost(&g, &rev) < cost(&g, &fwd));
    assert_eq!(best, rev);
    let roots: Vec<Id> = (0..5)
        .map(|k| {
            let c = g.constant(k as f64 + 2.0);
            let e = g.mul(c, v[0]);
            g.unary(Op1::Exp, e)
        })
        .collect();
    let chain = {
        let s = g.unary(Op1::Sin, v[0]);
        g.unary(Op1::Cos, s)
    };
    let roots: Vec<Id> = roots.iter().map(|&r| g.mul(r, chain)).collect();
    let fwd = g.jacobian_forward(&roots, &[0]);
    let rev = g.jacobian_reverse(&roots, &[0]);
    assert!(cost(&g, &fwd) < cost(&g, &rev), "{} against {}", cost(&g, &fwd), cost(&g, &rev));
    assert_eq!(g.jacobian(&roots, &[0], &[]), fwd);
}
