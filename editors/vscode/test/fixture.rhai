// fixture.rhai: a function for fixture.arm (`use "fixture.rhai"`), and the
// scopes the Rhai grammar must give its lines, marked as in fixture.arm.
/// Twice `x`: 0x10 and fn in a comment are no code.
// <--- comment.line.documentation.rhai punctuation.definition.comment.rhai
//             ^^^^^^^^^^^ comment.line.documentation.rhai - constant storage
fn twice(x) {
// <-- storage.type.function.rhai
// ^^^^^ entity.name.function.rhai
//       ^ variable.other.rhai
//          ^ meta.block.rhai punctuation.section.block.begin.rhai
    let s = "{ not a block } \t"; // { nor this
//  ^^^ meta.block.rhai storage.type.rhai
//           ^^^^^^^^^^^^^^^^ string.quoted.double.rhai - punctuation.section
//                           ^^ string.quoted.double.rhai constant.character.escape.rhai
//                                ^^^^^^^^^^^^^ comment.line.double-slash.rhai - punctuation.section
    let m = #{ n: 1_000, e: 2.5e-3, c: 'x' };
//          ^^ meta.map.rhai punctuation.section.map.begin.rhai
//             ^ meta.map.rhai variable.other.property.rhai
//                ^^^^^ constant.numeric.decimal.rhai
//                          ^^^^^^ constant.numeric.decimal.rhai
//                                     ^^^ string.quoted.single.rhai
//                                         ^ punctuation.section.map.end.rhai
    if x >= 0 && m.n != 0 { x * 2 } else { -x * 2 }
//  ^^ keyword.control.rhai
//       ^^ keyword.operator.comparison.rhai
//            ^^ keyword.operator.logical.rhai
//                 ^ variable.other.property.rhai
//                                  ^^^^ keyword.control.rhai
}
// <- meta.block.rhai punctuation.section.block.end.rhai
