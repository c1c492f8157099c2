//! Graph helpers of validation: the evaluation order of named expressions and the cycles
//! that prevent one, among named expressions or declared signal derivatives.

use super::raw;
use indexmap::IndexMap;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Kahn's algorithm on `uses[i]` (the nodes node `i` needs first), the smallest ready index
/// first: the order, and for each node how many of its uses were never done (> 0 on a cycle
/// or after one).
pub(super) fn kahn(uses: &[Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let mut used_by: Vec<Vec<usize>> = vec![Vec::new(); uses.len()];
    for (i, u) in uses.iter().enumerate() {
        for &j in u {
            used_by[j].push(i);
        }
    }
    let mut waiting: Vec<usize> = uses.iter().map(Vec::len).collect();
    let mut ready: BinaryHeap<Reverse<usize>> = (0..uses.len())
        .filter(|&i| waiting[i] == 0)
        .map(Reverse)
        .collect();
    let mut order = Vec::with_capacity(uses.len());
    while let Some(Reverse(i)) = ready.pop() {
        order.push(i);
        for &k in &used_by[i] {
            waiting[k] -= 1;
            if waiting[k] == 0 {
                ready.push(Reverse(k));
            }
        }
    }
    (order, waiting)
}

/// A cycle among the expressions left over by Kahn's algorithm (`waiting[i] > 0`): each of them
/// uses another left-over one, so following those uses from any of them closes a cycle.
/// The first index is repeated at the end.
pub(super) fn expression_cycle(uses: &[Vec<usize>], waiting: &[usize]) -> Vec<usize> {
    let left = |i: usize| waiting[i] > 0;
    let Some(start) = (0..waiting.len()).find(|&i| left(i)) else {
        return Vec::new();
    };
    let mut walk = vec![start];
    let mut seen = vec![usize::MAX; waiting.len()];
    seen[start] = 0;
    let mut at = start;
    while let Some(&next) = uses[at].iter().find(|&&j| left(j)) {
        if seen[next] != usize::MAX {
            let mut cycle = walk.split_off(seen[next]);
            cycle.push(next);
            return cycle;
        }
        seen[next] = walk.len();
        walk.push(next);
        at = next;
    }
    walk
}

/// A cycle of declared signal derivatives (`a` → its derivative `b` → … → `a`), by name,
/// the first name repeated at the end. Each signal has at most one derivative, so following
/// them from every signal once finds any cycle in linear time.
pub(super) fn derivative_cycle(m: &IndexMap<String, raw::Quantity>) -> Option<Vec<String>> {
    let next = |i: usize| m[i].derivative.as_ref().and_then(|d| m.get_index_of(d));
    // 0: not visited, 1: on the current walk, 2: leads to no cycle.
    let mut state = vec![0u8; m.len()];
    for start in 0..m.len() {
        let mut walk = Vec::new();
        let mut at = Some(start);
        while let Some(i) = at.filter(|&i| state[i] == 0) {
            state[i] = 1;
            walk.push(i);
            at = next(i);
        }
        if let Some(i) = at.filter(|&i| state[i] == 1) {
            let from = walk.iter().position(|&w| w == i).unwrap_or(0);
            let names = walk[from..].iter().chain([&i]);
            return Some(
                names
                    .map(|&w| m.get_index(w).map_or_else(String::new, |(k, _)| k.clone()))
                    .collect(),
            );
        }
        walk.iter().for_each(|&w| state[w] = 2);
    }
    None
}
