# expect: more than 10^30 plans
name: unordered_200
motions: [fetching]
objects: [p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13, p14, p15, p16, p17, p18, p19, p20, p21, p22, p23, p24, p25, p26, p27, p28, p29, p30, p31, p32, p33, p34, p35, p36, p37, p38, p39, p40, p41, p42, p43, p44, p45, p46, p47, p48, p49, p50, p51, p52, p53, p54, p55, p56, p57, p58, p59, p60, p61, p62, p63, p64, p65, p66, p67, p68, p69, p70, p71, p72, p73, p74, p75, p76, p77, p78, p79, p80, p81, p82, p83, p84, p85, p86, p87, p88, p89, p90, p91, p92, p93, p94, p95, p96, p97, p98, p99, p100, p101, p102, p103, p104, p105, p106, p107, p108, p109, p110, p111, p112, p113, p114, p115, p116, p117, p118, p119, p120, p121, p122, p123, p124, p125, p126, p127, p128, p129, p130, p131, p132, p133, p134, p135, p136, p137, p138, p139, p140, p141, p142, p143, p144, p145, p146, p147, p148, p149, p150, p151, p152, p153, p154, p155, p156, p157, p158, p159, p160, p161, p162, p163, p164, p165, p166, p167, p168, p169, p170, p171, p172, p173, p174, p175, p176, p177, p178, p179, p180, p181, p182, p183, p184, p185, p186, p187, p188, p189, p190, p191, p192, p193, p194, p195, p196, p197, p198, p199]
actions:
  fetching_0: {motion: fetching, object: p0}
  fetching_1: {motion: fetching, object: p1}
  fetching_2: {motion: fetching, object: p2}
  fetching_3: {motion: fetching, object: p3}
  fetching_4: {motion: fetching, object: p4}
  fetching_5: {motion: fetching, object: p5}
  fetching_6: {motion: fetching, object: p6}
  fetching_7: {motion: fetching, object: p7}
  fetching_8: {motion: fetching, object: p8}
  fetching_9: {motion: fetching, object: p9}
  fetching_10: {motion: fetching, object: p10}
  fetching_11: {motion: fetching, object: p11}
  fetching_12: {motion: fetching, object: p12}
  fetching_13: {motion: fetching, object: p13}
  fetching_14: {motion: fetching, object: p14}
  fetching_15: {motion: fetching, object: p15}
  fetching_16: {motion: fetching, object: p16}
  fetching_17: {motion: fetching, object: p17}
  fetching_18: {motion: fetching, object: p18}
  fetching_19: {motion: fetching, object: p19}
  fetching_20: {motion: fetching, object: p20}
  fetching_21: {motion: fetching, object: p21}
  fetching_22: {motion: fetching, object: p22}
  fetching_23: {motion: fetching, object: p23}
  fetching_24: {motion: fetching, object: p24}
  fetching_25: {motion: fetching, object: p25}
  fetching_26: {motion: fetching, object: p26}
  fetching_27: {motion: fetching, object: p27}
  fetching_28: {motion: fetching, object: p28}
  fetching_29: {motion: fetching, object: p29}
  fetching_30: {motion: fetching, object: p30}
  fetching_31: {motion: fetching, object: p31}
  fetching_32: {motion: fetching, object: p32}
  fetching_33: {motion: fetching, object: p33}
  fetching_34: {motion: fetching, object: p34}
  fetching_35: {motion: fetching, object: p35}
  fetching_36: {motion: fetching, object: p36}
  fetching_37: {motion: fetching, object: p37}
  fetching_38: {motion: fetching, object: p38}
  fetching_39: {motion: fetching, object: p39}
  fetching_40: {motion: fetching, object: p40}
  fetching_41: {motion: fetching, object: p41}
  fetching_42: {motion: fetching, object: p42}
  fetching_43: {motion: fetching, object: p43}
  fetching_44: {motion: fetching, object: p44}
  fetching_45: {motion: fetching, object: p45}
  fetching_46: {motion: fetching, object: p46}
  fetching_47: {motion: fetching, object: p47}
  fetching_48: {motion: fetching, object: p48}
  fetching_49: {motion: fetching, object: p49}
  fetching_50: {motion: fetching, object: p50}
  fetching_51: {motion: fetching, object: p51}
  fetching_52: {motion: fetching, object: p52}
  fetching_53: {motion: fetching, object: p53}
  fetching_54: {motion: fetching, object: p54}
  fetching_55: {motion: fetching, object: p55}
  fetching_56: {motion: fetching, object: p56}
  fetching_57: {motion: fetching, object: p57}
  fetching_58: {motion: fetching, object: p58}
  fetching_59: {motion: fetching, object: p59}
  fetching_60: {motion: fetching, object: p60}
  fetching_61: {motion: fetching, object: p61}
  fetching_62: {motion: fetching, object: p62}
  fetching_63: {motion: fetching, object: p63}
  fetching_64: {motion: fetching, object: p64}
  fetching_65: {motion: fetching, object: p65}
  fetching_66: {motion: fetching, object: p66}
  fetching_67: {motion: fetching, object: p67}
  fetching_68: {motion: fetching, object: p68}
  fetching_69: {motion: fetching, object: p69}
  fetching_70: {motion: fetching, object: p70}
  fetching_71: {motion: fetching, object: p71}
  fetching_72: {motion: fetching, object: p72}
  fetching_73: {motion: fetching, object: p73}
  fetching_74: {motion: fetching, object: p74}
  fetching_75: {motion: fetching, object: p75}
  fetching_76: {motion: fetching, object: p76}
  fetching_77: {motion: fetching, object: p77}
  fetching_78: {motion: fetching, object: p78}
  fetching_79: {motion: fetching, object: p79}
  fetching_80: {motion: fetching, object: p80}
  fetching_81: {motion: fetching, object: p81}
  fetching_82: {motion: fetching, object: p82}
  fetching_83: {motion: fetching, object: p83}
  fetching_84: {motion: fetching, object: p84}
  fetching_85: {motion: fetching, object: p85}
  fetching_86: {motion: fetching, object: p86}
  fetching_87: {motion: fetching, object: p87}
  fetching_88: {motion: fetching, object: p88}
  fetching_89: {motion: fetching, object: p89}
  fetching_90: {motion: fetching, object: p90}
  fetching_91: {motion: fetching, object: p91}
  fetching_92: {motion: fetching, object: p92}
  fetching_93: {motion: fetching, object: p93}
  fetching_94: {motion: fetching, object: p94}
  fetching_95: {motion: fetching, object: p95}
  fetching_96: {motion: fetching, object: p96}
  fetching_97: {motion: fetching, object: p97}
  fetching_98: {motion: fetching, object: p98}
  fetching_99: {motion: fetching, object: p99}
  fetching_100: {motion: fetching, object: p100}
  fetching_101: {motion: fetching, object: p101}
  fetching_102: {motion: fetching, object: p102}
  fetching_103: {motion: fetching, object: p103}
  fetching_104: {motion: fetching, object: p104}
  fetching_105: {motion: fetching, object: p105}
  fetching_106: {motion: fetching, object: p106}
  fetching_107: {motion: fetching, object: p107}
  fetching_108: {motion: fetching, object: p108}
  fetching_109: {motion: fetching, object: p109}
  fetching_110: {motion: fetching, object: p110}
  fetching_111: {motion: fetching, object: p111}
  fetching_112: {motion: fetching, object: p112}
  fetching_113: {motion: fetching, object: p113}
  fetching_114: {motion: fetching, object: p114}
  fetching_115: {motion: fetching, object: p115}
  fetching_116: {motion: fetching, object: p116}
  fetching_117: {motion: fetching, object: p117}
  fetching_118: {motion: fetching, object: p118}
  fetching_119: {motion: fetching, object: p119}
  fetching_120: {motion: fetching, object: p120}
  fetching_121: {motion: fetching, object: p121}
  fetching_122: {motion: fetching, object: p122}
  fetching_123: {motion: fetching, object: p123}
  fetching_124: {motion: fetching, object: p124}
  fetching_125: {motion: fetching, object: p125}
  fetching_126: {motion: fetching, object: p126}
  fetching_127: {motion: fetching, object: p127}
  fetching_128: {motion: fetching, object: p128}
  fetching_129: {motion: fetching, object: p129}
  fetching_130: {motion: fetching, object: p130}
  fetching_131: {motion: fetching, object: p131}
  fetching_132: {motion: fetching, object: p132}
  fetching_133: {motion: fetching, object: p133}
  fetching_134: {motion: fetching, object: p134}
  fetching_135: {motion: fetching, object: p135}
  fetching_136: {motion: fetching, object: p136}
  fetching_137: {motion: fetching, object: p137}
  fetching_138: {motion: fetching, object: p138}
  fetching_139: {motion: fetching, object: p139}
  fetching_140: {motion: fetching, object: p140}
  fetching_141: {motion: fetching, object: p141}
  fetching_142: {motion: fetching, object: p142}
  fetching_143: {motion: fetching, object: p143}
  fetching_144: {motion: fetching, object: p144}
  fetching_145: {motion: fetching, object: p145}
  fetching_146: {motion: fetching, object: p146}
  fetching_147: {motion: fetching, object: p147}
  fetching_148: {motion: fetching, object: p148}
  fetching_149: {motion: fetching, object: p149}
  fetching_150: {motion: fetching, object: p150}
  fetching_151: {motion: fetching, object: p151}
  fetching_152: {motion: fetching, object: p152}
  fetching_153: {motion: fetching, object: p153}
  fetching_154: {motion: fetching, object: p154}
  fetching_155: {motion: fetching, object: p155}
  fetching_156: {motion: fetching, object: p156}
  fetching_157: {motion: fetching, object: p157}
  fetching_158: {motion: fetching, object: p158}
  fetching_159: {motion: fetching, object: p159}
  fetching_160: {motion: fetching, object: p160}
  fetching_161: {motion: fetching, object: p161}
  fetching_162: {motion: fetching, object: p162}
  fetching_163: {motion: fetching, object: p163}
  fetching_164: {motion: fetching, object: p164}
  fetching_165: {motion: fetching, object: p165}
  fetching_166: {motion: fetching, object: p166}
  fetching_167: {motion: fetching, object: p167}
  fetching_168: {motion: fetching, object: p168}
  fetching_169: {motion: fetching, object: p169}
  fetching_170: {motion: fetching, object: p170}
  fetching_171: {motion: fetching, object: p171}
  fetching_172: {motion: fetching, object: p172}
  fetching_173: {motion: fetching, object: p173}
  fetching_174: {motion: fetching, object: p174}
  fetching_175: {motion: fetching, object: p175}
  fetching_176: {motion: fetching, object: p176}
  fetching_177: {motion: fetching, object: p177}
  fetching_178: {motion: fetching, object: p178}
  fetching_179: {motion: fetching, object: p179}
  fetching_180: {motion: fetching, object: p180}
  fetching_181: {motion: fetching, object: p181}
  fetching_182: {motion: fetching, object: p182}
  fetching_183: {motion: fetching, object: p183}
  fetching_184: {motion: fetching, object: p184}
  fetching_185: {motion: fetching, object: p185}
  fetching_186: {motion: fetching, object: p186}
  fetching_187: {motion: fetching, object: p187}
  fetching_188: {motion: fetching, object: p188}
  fetching_189: {motion: fetching, object: p189}
  fetching_190: {motion: fetching, object: p190}
  fetching_191: {motion: fetching, object: p191}
  fetching_192: {motion: fetching, object: p192}
  fetching_193: {motion: fetching, object: p193}
  fetching_194: {motion: fetching, object: p194}
  fetching_195: {motion: fetching, object: p195}
  fetching_196: {motion: fetching, object: p196}
  fetching_197: {motion: fetching, object: p197}
  fetching_198: {motion: fetching, object: p198}
  fetching_199: {motion: fetching, object: p199}
subtasks:
  s0: {steps: [fetching_0]}
  s1: {steps: [fetching_1]}
  s2: {steps: [fetching_2]}
  s3: {steps: [fetching_3]}
  s4: {steps: [fetching_4]}
  s5: {steps: [fetching_5]}
  s6: {steps: [fetching_6]}
  s7: {steps: [fetching_7]}
  s8: {steps: [fetching_8]}
  s9: {steps: [fetching_9]}
  s10: {steps: [fetching_10]}
  s11: {steps: [fetching_11]}
  s12: {steps: [fetching_12]}
  s13: {steps: [fetching_13]}
  s14: {steps: [fetching_14]}
  s15: {steps: [fetching_15]}
  s16: {steps: [fetching_16]}
  s17: {steps: [fetching_17]}
  s18: {steps: [fetching_18]}
  s19: {steps: [fetching_19]}
  s20: {steps: [fetching_20]}
  s21: {steps: [fetching_21]}
  s22: {steps: [fetching_22]}
  s23: {steps: [fetching_23]}
  s24: {steps: [fetching_24]}
  s25: {steps: [fetching_25]}
  s26: {steps: [fetching_26]}
  s27: {steps: [fetching_27]}
  s28: {steps: [fetching_28]}
  s29: {steps: [fetching_29]}
  s30: {steps: [fetching_30]}
  s31: {steps: [fetching_31]}
  s32: {steps: [fetching_32]}
  s33: {steps: [fetching_33]}
  s34: {steps: [fetching_34]}
  s35: {steps: [fetching_35]}
  s36: {steps: [fetching_36]}
  s37: {steps: [fetching_37]}
  s38: {steps: [fetching_38]}
  s39: {steps: [fetching_39]}
  s40: {steps: [fetching_40]}
  s41: {steps: [fetching_41]}
  s42: {steps: [fetching_42]}
  s43: {steps: [fetching_43]}
  s44: {steps: [fetching_44]}
  s45: {steps: [fetching_45]}
  s46: {steps: [fetching_46]}
  s47: {steps: [fetching_47]}
  s48: {steps: [fetching_48]}
  s49: {steps: [fetching_49]}
  s50: {steps: [fetching_50]}
  s51: {steps: [fetching_51]}
  s52: {steps: [fetching_52]}
  s53: {steps: [fetching_53]}
  s54: {steps: [fetching_54]}
  s55: {steps: [fetching_55]}
  s56: {steps: [fetching_56]}
  s57: {steps: [fetching_57]}
  s58: {steps: [fetching_58]}
  s59: {steps: [fetching_59]}
  s60: {steps: [fetching_60]}
  s61: {steps: [fetching_61]}
  s62: {steps: [fetching_62]}
  s63: {steps: [fetching_63]}
  s64: {steps: [fetching_64]}
  s65: {steps: [fetching_65]}
  s66: {steps: [fetching_66]}
  s67: {steps: [fetching_67]}
  s68: {steps: [fetching_68]}
  s69: {steps: [fetching_69]}
  s70: {steps: [fetching_70]}
  s71: {steps: [fetching_71]}
  s72: {steps: [fetching_72]}
  s73: {steps: [fetching_73]}
  s74: {steps: [fetching_74]}
  s75: {steps: [fetching_75]}
  s76: {steps: [fetching_76]}
  s77: {steps: [fetching_77]}
  s78: {steps: [fetching_78]}
  s79: {steps: [fetching_79]}
  s80: {steps: [fetching_80]}
  s81: {steps: [fetching_81]}
  s82: {steps: [fetching_82]}
  s83: {steps: [fetching_83]}
  s84: {steps: [fetching_84]}
  s85: {steps: [fetching_85]}
  s86: {steps: [fetching_86]}
  s87: {steps: [fetching_87]}
  s88: {steps: [fetching_88]}
  s89: {steps: [fetching_89]}
  s90: {steps: [fetching_90]}
  s91: {steps: [fetching_91]}
  s92: {steps: [fetching_92]}
  s93: {steps: [fetching_93]}
  s94: {steps: [fetching_94]}
  s95: {steps: [fetching_95]}
  s96: {steps: [fetching_96]}
  s97: {steps: [fetching_97]}
  s98: {steps: [fetching_98]}
  s99: {steps: [fetching_99]}
  s100: {steps: [fetching_100]}
  s101: {steps: [fetching_101]}
  s102: {steps: [fetching_102]}
  s103: {steps: [fetching_103]}
  s104: {steps: [fetching_104]}
  s105: {steps: [fetching_105]}
  s106: {steps: [fetching_106]}
  s107: {steps: [fetching_107]}
  s108: {steps: [fetching_108]}
  s109: {steps: [fetching_109]}
  s110: {steps: [fetching_110]}
  s111: {steps: [fetching_111]}
  s112: {steps: [fetching_112]}
  s113: {steps: [fetching_113]}
  s114: {steps: [fetching_114]}
  s115: {steps: [fetching_115]}
  s116: {steps: [fetching_116]}
  s117: {steps: [fetching_117]}
  s118: {steps: [fetching_118]}
  s119: {steps: [fetching_119]}
  s120: {steps: [fetching_120]}
  s121: {steps: [fetching_121]}
  s122: {steps: [fetching_122]}
  s123: {steps: [fetching_123]}
  s124: {steps: [fetching_124]}
  s125: {steps: [fetching_125]}
  s126: {steps: [fetching_126]}
  s127: {steps: [fetching_127]}
  s128: {steps: [fetching_128]}
  s129: {steps: [fetching_129]}
  s130: {steps: [fetching_130]}
  s131: {steps: [fetching_131]}
  s132: {steps: [fetching_132]}
  s133: {steps: [fetching_133]}
  s134: {steps: [fetching_134]}
  s135: {steps: [fetching_135]}
  s136: {steps: [fetching_136]}
  s137: {steps: [fetching_137]}
  s138: {steps: [fetching_138]}
  s139: {steps: [fetching_139]}
  s140: {steps: [fetching_140]}
  s141: {steps: [fetching_141]}
  s142: {steps: [fetching_142]}
  s143: {steps: [fetching_143]}
  s144: {steps: [fetching_144]}
  s145: {steps: [fetching_145]}
  s146: {steps: [fetching_146]}
  s147: {steps: [fetching_147]}
  s148: {steps: [fetching_148]}
  s149: {steps: [fetching_149]}
  s150: {steps: [fetching_150]}
  s151: {steps: [fetching_151]}
  s152: {steps: [fetching_152]}
  s153: {steps: [fetching_153]}
  s154: {steps: [fetching_154]}
  s155: {steps: [fetching_155]}
  s156: {steps: [fetching_156]}
  s157: {steps: [fetching_157]}
  s158: {steps: [fetching_158]}
  s159: {steps: [fetching_159]}
  s160: {steps: [fetching_160]}
  s161: {steps: [fetching_161]}
  s162: {steps: [fetching_162]}
  s163: {steps: [fetching_163]}
  s164: {steps: [fetching_164]}
  s165: {steps: [fetching_165]}
  s166: {steps: [fetching_166]}
  s167: {steps: [fetching_167]}
  s168: {steps: [fetching_168]}
  s169: {steps: [fetching_169]}
  s170: {steps: [fetching_170]}
  s171: {steps: [fetching_171]}
  s172: {steps: [fetching_172]}
  s173: {steps: [fetching_173]}
  s174: {steps: [fetching_174]}
  s175: {steps: [fetching_175]}
  s176: {steps: [fetching_176]}
  s177: {steps: [fetching_177]}
  s178: {steps: [fetching_178]}
  s179: {steps: [fetching_179]}
  s180: {steps: [fetching_180]}
  s181: {steps: [fetching_181]}
  s182: {steps: [fetching_182]}
  s183: {steps: [fetching_183]}
  s184: {steps: [fetching_184]}
  s185: {steps: [fetching_185]}
  s186: {steps: [fetching_186]}
  s187: {steps: [fetching_187]}
  s188: {steps: [fetching_188]}
  s189: {steps: [fetching_189]}
  s190: {steps: [fetching_190]}
  s191: {steps: [fetching_191]}
  s192: {steps: [fetching_192]}
  s193: {steps: [fetching_193]}
  s194: {steps: [fetching_194]}
  s195: {steps: [fetching_195]}
  s196: {steps: [fetching_196]}
  s197: {steps: [fetching_197]}
  s198: {steps: [fetching_198]}
  s199: {steps: [fetching_199]}
