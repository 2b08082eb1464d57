//! The graph's derivatives against differences and exact values, and its
//! hash-consing and simplifications.

use super::*;

fn fd(g: &Graph, root: Id, x: &[f64], j: usize) -> f64 {
    let h = 1e-6 * (1.0 + x[j].abs());
    let mut xp = x.to_vec();
    let mut xm = x.to_vec();
    xp[j] += h;
    xm[j] -= h;
    (g.eval(&[root], &xp)[0] - g.eval(&[root], &xm)[0]) / (2.0 * h)
}

#[test]
#[allow(clippy::needless_range_loop, reason = "`i` and `j` index the Hessian, the gradient and the point together")]
fn hessian_matches_differences_of_the_gradient() {
    // f = sin(x0 x1) + x2^3 / x0 + atan2(x1, x2), with x3 a multiplier-like var.
    let mut g = Graph::new();
    let v: Vec<Id> = (0..4).map(|i| g.var(i)).collect();
    let p = g.mul(v[0], v[1]);
    let s = g.unary(Op1::Sin, p);
    let c = g.powi(v[2], 3);
    let q = g.div(c, v[0]);
    let a = g.atan2(v[1], v[2]);
    let t = g.add(s, q);
    let t = g.add(t, a);
    let f = g.mul(v[3], t);
    let vars = [0, 1, 2];
    let h = g.hessian(f, &vars);
    let grad = g.jacobian_reverse(&[f], &vars).swap_remove(0);
    let x = [0.7, -1.3, 0.4, 1.7];
    for i in 0..3 {
        for j in 0..3 {
            let exact = if j <= i { g.eval(&[h[i][j]], &x)[0] } else { 0.0 };
            let want = if j <= i { fd(&g, grad[i], &x, j) } else { 0.0 };
            assert!((exact - want).abs() < 1e-6 * (1.0 + want.abs()), "({i}, {j}): {exact} against {want}");
        }
    }
}

#[test]
#[allow(clippy::needless_range_loop, reason = "`i` and `j` index the Hessian, the gradient and the point together")]
fn derivatives_through_a_guarded_division_are_finite_at_the_guard() {
    // f = if |w| < 1e-3 { v cos(w) } else { v sin(w) / w }, at w = 0:
    // the branch not taken has partials 1 / w.
    let mut g = Graph::new();
    let (v, w) = (g.var(0), g.var(1));
    let abs_w = g.unary(Op1::Abs, w);
    let small = g.constant(1e-3);
    let cos = g.unary(Op1::Cos, w);
    let then = g.mul(v, cos);
    let sin = g.unary(Op1::Sin, w);
    let vs = g.mul(v, sin);
    let other = g.div(vs, w);
    let f = g.select(Cmp::Lt, abs_w, small, then, other);
    let vars = [0, 1];
    let x = [0.6, 0.0];
    let grad = g.jacobian(&[f], &vars, &[f]).swap_remove(0);
    let h = g.hessian(f, &vars);
    // Of the branch taken, v cos(w): (cos w, -v sin w), [[0, -sin w], [-sin w, -v cos w]].
    let want_grad = [1.0, 0.0];
    let want_h = [[0.0, 0.0], [0.0, -0.6]];
    for i in 0..2 {
        assert_eq!(g.eval(&[grad[i]], &x)[0], want_grad[i], "gradient {i}");
        for j in 0..=i {
            assert_eq!(g.eval(&[h[i][j]], &x)[0], want_h[i][j], "Hessian ({i}, {j})");
        }
    }
}

#[test]
fn hash_consing_shares_nodes() {
    let mut g = Graph::new();
    let x = g.var(0);
    let y = g.var(1);
    let a = g.add(x, y);
    let b = g.add(y, x);
    assert_eq!(a, b, "commutative operands are ordered");
    let s1 = g.unary(Op1::Sin, a);
    let s2 = g.unary(Op1::Sin, b);
    assert_eq!(s1, s2);
}

#[test]
fn simplifications() {
    let mut g = Graph::new();
    let x = g.var(0);
    let zero = g.constant(0.0);
    let one = g.constant(1.0);
    assert_eq!(g.mul(x, zero), Graph::ZERO);
    assert_eq!(g.mul(one, x), x);
    assert_eq!(g.add(x, zero), x);
    assert_eq!(g.sub(x, x), Graph::ZERO);
    let nx = g.neg(x);
    assert_eq!(g.neg(nx), x);
    let two = g.constant(2.0);
    let three = g.constant(3.0);
    let c = g.mul(two, three);
    assert_eq!(g.as_const(c), Some(6.0));
    let x2 = g.mul(x, x);
    assert_eq!(g.node(x2), Node::Powi(x, 2));
    let tx = g.mul(two, x);
    let ttx = g.mul(three, tx);
    assert_eq!(g.node(ttx), Node::Binary(Op2::Mul, g.constant(6.0), x));
}

#[test]
fn derivatives_match_finite_differences_both_modes() {
    let mut g = Graph::new();
    let x = g.var(0);
    let y = g.var(1);
    let z = g.var(2);
    // A soup of every operation.
    let mut terms = Vec::new();
    let xy = g.mul(x, y);
    terms.push(g.unary(Op1::Sin, xy));
    let c = g.unary(Op1::Cos, z);
    terms.push(g.div(c, y));
    terms.push(g.atan2(y, x));
    let e = g.unary(Op1::Exp, x);
    terms.push(g.unary(Op1::Ln, e));
    let r2 = g.add(xy, z);
    let sq = g.unary(Op1::Sqrt, r2);
    terms.push(g.powi(sq, 3));
    terms.push(g.pow(y, z));
    terms.push(g.unary(Op1::Tanh, z));
    terms.push(g.unary(Op1::Atan, xy));
    let half = g.constant(0.5);
    let xs = g.mul(half, x);
    terms.push(g.unary(Op1::Asin, xs));
    terms.push(g.unary(Op1::Acos, xs));
    terms.push(g.unary(Op1::Tan, xs));
    terms.push(g.unary(Op1::Sinh, y));
    terms.push(g.unary(Op1::Cosh, y));
    let d = g.sub(x, z);
    terms.push(g.unary(Op1::Abs, d));
    terms.push(g.select(Cmp::Lt, x, y, xy, r2));
    let vars = [0, 1, 2];
    let fwd = g.jacobian_forward(&terms, &vars);
    let rev = g.jacobian_reverse(&terms, &vars);
    let pt = [0.7, 1.3, 0.4];
    for (i, &t) in terms.iter().enumerate() {
        for j in 0..3 {
            let want = fd(&g, t, &pt, j);
            for (mode, jac) in [("forward", &fwd), ("reverse", &rev)] {
                let got = g.eval(&[jac[i][j]], &pt)[0];
                assert!((got - want).abs() <= 1e-6 * (1.0 + want.abs()), "{mode} term {i} var {j}: got {got}, want {want}");
            }
        }
    }
}

#[test]
fn structural_zeros_are_the_zero_node() {
    let mut g = Graph::new();
    let x = g.var(0);
    let y = g.var(1);
    let s = g.unary(Op1::Sin, x);
    let jac = g.jacobian(&[s, y], &[0, 1], &[]);
    assert_eq!(jac[0][1], Graph::ZERO);
    assert_eq!(jac[1][0], Graph::ZERO);
    assert_eq!(jac[1][1], Graph::ONE);
}

#[test]
fn substitution_composes() {
    let mut g = Graph::new();
    let x = g.var(0);
    let s = g.unary(Op1::Sin, x);
    let two = g.constant(2.0);
    let x2 = g.mul(two, x);
    let out = g.substitute(&[s], &[Some(x2)]);
    assert_eq!(g.eval(&out, &[0.3])[0], (0.6f64).sin());
}

#[test]
fn counts_share_subexpressions() {
    let mut g = Graph::new();
    let x = g.var(0);
    let s = g.unary(Op1::Sin, x);
    let a = g.mul(s, s); // powi(s, 2)
    let b = g.add(a, s);
    assert_eq!(g.dag_ops(&[b]), 3);
    assert_eq!(g.tree_ops(&[b]), 4);
}
