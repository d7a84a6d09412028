//! The pipeline as a graph: a cycle of direct links (which no tick could order), and the
//! order the scheduler steps the nodes in.

use crate::sron::Span;

/// A cycle as a list of edge indices, if the direct links have one.
pub(super) fn find_cycle(n: usize, edges: &[(usize, usize, Span)]) -> Option<Vec<usize>> {
    // Iterative DFS with colours; on a back edge, walk the parent edges back.
    let mut adj: Vec<Vec<usize>> = vec![vec![]; n];
    for (k, e) in edges.iter().enumerate() {
        adj[e.0].push(k);
    }
    let mut colour = vec![0u8; n];
    let mut parent_edge: Vec<Option<usize>> = vec![None; n];
    for s in 0..n {
        if colour[s] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(s, 0)];
        colour[s] = 1;
        while let Some(&mut (v, ref mut next)) = stack.last_mut() {
            if *next < adj[v].len() {
                let e = adj[v][*next];
                *next += 1;
                let w = edges[e].1;
                if colour[w] == 0 {
                    colour[w] = 1;
                    parent_edge[w] = Some(e);
                    stack.push((w, 0));
                } else if colour[w] == 1 {
                    let mut cyc = vec![e];
                    let mut x = v;
                    while x != w {
                        let pe = parent_edge[x].expect("on the DFS path");
                        cyc.push(pe);
                        x = edges[pe].0;
                    }
                    cyc.reverse();
                    return Some(cyc);
                }
            } else {
                colour[v] = 2;
                stack.pop();
            }
        }
    }
    None
}

/// Kahn's algorithm; among ready nodes the one declared first goes first, so the order
/// (and every run) is deterministic.
pub(super) fn topo_order(n: usize, edges: &[(usize, usize)]) -> Vec<usize> {
    let mut indeg = vec![0usize; n];
    for &(_, t) in edges {
        indeg[t] += 1;
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n).find(|&i| !done[i] && indeg[i] == 0).expect("acyclic after validation");
        done[next] = true;
        order.push(next);
        for &(f, t) in edges {
            if f == next {
                indeg[t] -= 1;
            }
        }
    }
    order
}
